(golden: G2 half circles in the XZ and YZ planes from the origin, radius 5 mm)
(G18 G2 X10 Z0 I5 passes Z-5; G19 G2 Y10 Z0 J5 passes Z+5: clockwise seen from +Y and from +X)
G21 G90 G94 F100
G0 X0 Y0 Z0
G18 G2 X10 Z0 I5 K0
G0 X0 Y0 Z0
G19 G2 Y10 Z0 J5 K0
M2
