; The paper's circle (section 3.2) as a toolpath: radius 15 m about the frame's axis, one lap
; in 60 s (F = 2 pi 15000 mm / 60 s = 94247.78 mm/min), nozzle tip at Z = 2.2 m, so that with
; the print scenario's nozzle 0.8 m below the end-effector centre the centre is at z = 3 m.
; E: 1.5 mm per mm of path, as in house.gcode.
G21
G90
M83
G0 X15000 Y0 Z2200
G3 X-15000 Y0 I-15000 J0 E70685.835 F94247.78
G3 X15000 Y0 I15000 J0 E70685.835
