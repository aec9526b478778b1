# cell: the oneTBB flow graph, the supervisor, capture and the cameras, pick choice, the
# simulated robot, the cell's metrics. Uses stages, sim, robot_link.
option(BINPICK_WITH_ZIVID "Build the Zivid camera adapter when the Zivid SDK is found" ON)
if(BINPICK_WITH_ZIVID)
  find_package(Zivid QUIET COMPONENTS Core)
endif()
# Aravis (Debian's libaravis-dev) for GigE Vision cameras: glib's headers stay inside
# genicam_camera.cpp. Its include directories and libraries only, not its -pthread (which
# defines _REENTRANT and so would void the precompiled header for every file it reaches).
find_package(PkgConfig REQUIRED)
pkg_check_modules(ARAVIS REQUIRED aravis-0.8)
set(BINPICK_ARAVIS_INCLUDE_DIRS ${ARAVIS_INCLUDE_DIRS} CACHE INTERNAL "")
set(BINPICK_ARAVIS_LIBRARIES ${ARAVIS_LINK_LIBRARIES} CACHE INTERNAL "")
binpick_layer(cell SOURCES camera.cpp sim_robot.cpp metrics.cpp cell.cpp graph.cpp capture.cpp
  supervisor.cpp status.cpp pick_frames.cpp genicam_camera.cpp
  PUBLIC binpick_stages binpick_sim binpick_robot_link TBB::tbb spdlog::spdlog)
target_include_directories(binpick_cell SYSTEM PRIVATE ${ARAVIS_INCLUDE_DIRS})
target_link_libraries(binpick_cell PRIVATE ${ARAVIS_LINK_LIBRARIES})
target_compile_definitions(binpick_cell PRIVATE BINPICK_VERSION="${PROJECT_VERSION}")
if(Zivid_FOUND)
  message(STATUS "Zivid SDK found: building the Zivid camera adapter")
  target_sources(binpick_cell PRIVATE zivid_camera.cpp)
  target_compile_definitions(binpick_cell PUBLIC BINPICK_HAVE_ZIVID=1)
  target_link_libraries(binpick_cell PRIVATE Zivid::Core)
endif()
binpick_use_pch(binpick_cell)
