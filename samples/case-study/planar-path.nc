%
(Planar test path for the tool-path study of Clinton, Zhang & Wavering 1996, section 6)
(Spindle vertical, one contour in a plane: a 200 x 120 mm rectangle with 20 mm corner radii,)
(then a 50 mm radius circle and a diagonal. Work zero at the centre of the rectangle, Z0 on the cut plane.)
(Place it with --offset X,Y,Z: the paper ran the same path at z = 300, 700 and 1200 mm.)
G21 G90 G17 G94
G0 Z20
G0 X-80 Y-60
G0 Z0 (the case study is planar: reach the cut plane at rapid so only the contour counts as cutting)
G1 X80 F1500
G3 X100 Y-40 I0 J20
G1 Y40
G3 X80 Y60 I-20 J0
G1 X-80
G3 X-100 Y40 I0 J-20
G1 Y-40
G3 X-80 Y-60 I20 J0
G1 X-50 Y0
G2 X-50 Y0 I50 J0
G1 X50 Y-30
G0 Z20
M30
%
