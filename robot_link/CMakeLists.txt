# robot_link: the PC side of the controller protocols (PROTOCOL.md): the RobotLink interface,
# the line-protocol client of the MotoPlus application, the HSES client. Uses core; no PCL.
find_package(Threads REQUIRED)
binpick_layer(robot_link
  SOURCES robot.cpp pose_check.cpp line_protocol.cpp secret_file.cpp motoplus_link.cpp hses_codec.cpp
    hses_link.cpp
  PUBLIC binpick_core Threads::Threads
  PRIVATE OpenSSL::Crypto)
