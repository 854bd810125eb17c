(golden: incremental helix, two full turns of radius 10 mm, 5 mm down, at 600 mm/min)
(end point 10 0 -5; length sqrt[[2*2*pi*10]^2 + 5^2] = 125.7629 mm; time 12.57629 s)
G21 G17 G90 G94
G0 X10 Y0 Z0
F600
G91
G3 X0 Y0 Z-5 I-10 J0 P2
G90
M2
