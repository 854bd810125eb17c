(golden: R-form arcs of both signs from 0,0 to 10,0 with radius 10 mm)
(G2 R+10: 60 deg, centre 5,-8.6603 ; G2 R-10: 300 deg, centre 5,+8.6603)
(G3 R+10: 60 deg, centre 5,+8.6603 ; G3 R-10: 300 deg, centre 5,-8.6603)
G21 G17 G90 G94 F100
G0 X0 Y0 Z0
G2 X10 Y0 R10
G0 X0 Y0
G2 X10 Y0 R-10
G0 X0 Y0
G3 X10 Y0 R10
G0 X0 Y0
G3 X10 Y0 R-10
M2
