# P500 as printed by the thesis' controller (0.001 mm, 0.0001 deg, R = Rz*Ry*Rx)
P500: [513422, -147647, -445163, -1799952, 21, -999981]
