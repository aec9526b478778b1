# the same pose, flat keys, millimetres declared
units: mm
x: 513.422
y: -147.647
z: -445.163
qx: -0.642800344
qy: 0.766033757
qz: -0.000020234
qw: 0.000041121
