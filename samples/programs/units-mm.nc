(golden: the G21 twin of units-inch.nc; every length is the inch value times 25.4)
G21 G90 G17 G94
F254
G0 X0 Y0 Z25.4
G1 Z-2.54
G1 X50.8 Y25.4
G2 X76.2 Y0 I0 J-25.4
G3 X50.8 Y-25.4 R25.4
G91 G1 X-12.7 Y12.7
G90 G0 Z25.4
G4 P0.5
M2
