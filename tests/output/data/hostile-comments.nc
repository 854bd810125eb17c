%
; (<script>alert(1)</script>)
(RS274NGC has no nested comments, so the parenthesised form of the issue's comment goes after a semicolon)
(<script>alert</script>)
(a comment with "quotes" & <b>markup</b> and 'apostrophes')
G21 G90 G17 G94
G0 Z20
G0 X-40 Y-30
G1 Z0 F500 ; <img src=x onerror=alert(2)>
G1 X40 F1500
G3 X40 Y30 I0 J30
G1 X-40
G1 Y-30
G0 Z20
M30
%
