(golden: G83 peck drilling, R plane 2, bottom -10, peck 4: feed legs end at -2, -6, -10)
(between pecks: rapid out to R, rapid back to 0.254 mm above the last depth; G99 retract to R, then G98 to 10)
G21 G90 G17 G94 F100
G0 X0 Y0 Z10
G99 G83 X5 Y5 Z-10 R2 Q4
G0 Z10
G98 G83 X15 Y5 Z-10 R2 Q4
G80
M2
