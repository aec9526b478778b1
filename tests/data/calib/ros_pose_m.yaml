# flange pose in the robot base (geometry_msgs/Pose), metres as ROS publishes it
units: m
position: {x: 0.513422, y: -0.147647, z: -0.445163}
orientation: {x: -0.642800344, y: 0.766033757, z: -0.000020234, w: 0.000041121}
