# Installation and the Debian packages, included from the top-level CMakeLists.txt.
#
#   cmake --build build --target binpick binpick-controller-sim && (cd build && cpack -G DEB)
#   DESTDIR=/tmp/stage cmake --install build --prefix /opt/binpick   # a relocatable tree: the
#       binary finds <prefix>/share/binpick from its own path (/etc/binpick and the unit are
#       absolute for the package; -DBINPICK_INSTALL_SYSCONFDIR=etc/binpick
#       -DBINPICK_INSTALL_UNITDIR=lib/systemd/system keep them under the prefix)
#
# Two packages (CPack components):
#   binpick      (runtime) /usr/bin/binpick, /usr/bin/binpick-controller-sim, the systemd unit,
#                /etc/binpick/cell.yaml (a conffile), /usr/share/binpick/{config,data,motoplus},
#                /usr/share/doc/binpick. Depends from dpkg-shlibdeps (runtime libraries only).
#   binpick-dev  (dev) the localization libraries binpick_core, binpick_cloud and binpick_stages with their
#                headers and an exported CMake package: find_package(binpick) then
#                target_link_libraries(app PRIVATE binpick::binpick_stages).
#
# The libraries are static archives: the tools carry their own copy, so the runtime package has
# no private .so (no SONAME or RPATH to manage, nothing in ldconfig's path), and an embedding
# application links the stages into itself. Their PCL, TBB, yaml-cpp and nlohmann-json
# dependencies are found again by binpickConfig.cmake.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# `install` does not build the world first (tests and benchmarks are not installed); build the
# installed targets before installing or packaging, as scripts/package_test.sh does.
set(CMAKE_SKIP_INSTALL_ALL_DEPENDENCY ON)

# Absolute on purpose: a Debian package owns these paths whatever the prefix.
set(BINPICK_INSTALL_SYSCONFDIR "/etc/binpick" CACHE PATH "where the default cell.yaml goes")
set(BINPICK_INSTALL_UNITDIR "/lib/systemd/system" CACHE PATH "where the systemd unit goes")
set(BINPICK_INSTALL_SHAREDIR "${CMAKE_INSTALL_DATADIR}/binpick")
set(BINPICK_INSTALL_CMAKEDIR "${CMAKE_INSTALL_LIBDIR}/cmake/binpick")

# Only the libraries the binary really calls end up in NEEDED, hence in the package's Depends
# (PCL's CMake config hands every VTK and Boost library to the link line). Not with the
# sanitizers: that tree is never packaged.
if(NOT BINPICK_SANITIZE)
  target_link_options(binpick PRIVATE -Wl,--as-needed)
  target_link_options(binpick-controller-sim PRIVATE -Wl,--as-needed)
endif()

# --- runtime -----------------------------------------------------------------------------------
install(TARGETS binpick binpick-controller-sim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
        COMPONENT runtime)

# The simulator's demo secret of cell_motoplus.yaml, private to its owner as the link requires.
install(FILES ${PROJECT_SOURCE_DIR}/config/sim.secret DESTINATION ${BINPICK_INSTALL_SHAREDIR}/config
        PERMISSIONS OWNER_READ OWNER_WRITE COMPONENT runtime)

# The profiles refer to the model next to the sources (../tests/data/...); the installed copies
# refer to the installed data (../data/...). An installed binary finds both from its own
# location (configPath/dataPath in app/app_config.cpp).
file(GLOB BINPICK_CONFIG_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/config/*.yaml)
set(BINPICK_INSTALLED_CONFIG_DIR ${PROJECT_BINARY_DIR}/installed-config)
foreach(f ${BINPICK_CONFIG_FILES})
  get_filename_component(name ${f} NAME)
  file(READ ${f} text)
  string(REPLACE "../tests/data/" "../data/" text "${text}")
  file(WRITE ${BINPICK_INSTALLED_CONFIG_DIR}/${name}.tmp "${text}")
  configure_file(${BINPICK_INSTALLED_CONFIG_DIR}/${name}.tmp ${BINPICK_INSTALLED_CONFIG_DIR}/${name}
                 COPYONLY)
  install(FILES ${BINPICK_INSTALLED_CONFIG_DIR}/${name} DESTINATION ${BINPICK_INSTALL_SHAREDIR}/config
          COMPONENT runtime)
endforeach()

# What `binpick demo` and the profiles load: the meshes, the synthetic demo scene and its truth,
# PCL's milk scene and model (with PCL's licence).
install(FILES ${BINPICK_DATA_DIR}/README.md ${BINPICK_DATA_DIR}/bracket.stl
              ${BINPICK_DATA_DIR}/bushing.stl ${BINPICK_DATA_DIR}/bin_bracket.pcd
              ${BINPICK_DATA_DIR}/bin_bracket_truth.json
        DESTINATION ${BINPICK_INSTALL_SHAREDIR}/data COMPONENT runtime)
install(FILES ${BINPICK_DATA_DIR}/pcl/LICENSE.txt ${BINPICK_DATA_DIR}/pcl/milk.pcd
              ${BINPICK_DATA_DIR}/pcl/milk_cartoon_all_small_clorox.pcd
        DESTINATION ${BINPICK_INSTALL_SHAREDIR}/data/pcl COMPONENT runtime)

# The controller side, as documentation: the MotoPlus sources to build with Yaskawa's SDK, the
# INFORM jobs to load on the pendant, and the POSIX host shim.
install(FILES ${PROJECT_SOURCE_DIR}/motoplus/README.md ${PROJECT_SOURCE_DIR}/robot_link/PROTOCOL.md
        DESTINATION ${BINPICK_INSTALL_SHAREDIR}/motoplus COMPONENT runtime)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/motoplus/src ${PROJECT_SOURCE_DIR}/motoplus/jobs
                  ${PROJECT_SOURCE_DIR}/motoplus/host
        DESTINATION ${BINPICK_INSTALL_SHAREDIR}/motoplus COMPONENT runtime)

install(FILES ${PROJECT_SOURCE_DIR}/packaging/binpick.service DESTINATION ${BINPICK_INSTALL_UNITDIR}
        COMPONENT runtime)
install(FILES ${PROJECT_SOURCE_DIR}/packaging/cell.yaml DESTINATION ${BINPICK_INSTALL_SYSCONFDIR}
        COMPONENT runtime)
install(FILES ${PROJECT_SOURCE_DIR}/README.md ${PROJECT_SOURCE_DIR}/docs/operator.md
              ${PROJECT_SOURCE_DIR}/docs/configuration.md ${PROJECT_SOURCE_DIR}/docs/troubleshooting.md
              ${PROJECT_SOURCE_DIR}/docs/calibration.md
        DESTINATION ${CMAKE_INSTALL_DOCDIR} COMPONENT runtime)

# --- dev: the localization stages for embedding -----------------------------------------------
# Headers as the sources include them, "<layer>/<file>.hpp", under <includedir>/binpick.
install(TARGETS binpick_core binpick_cloud binpick_stages EXPORT binpickTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev)
foreach(layer core cloud stages)
  file(GLOB headers ${PROJECT_SOURCE_DIR}/${layer}/*.hpp)
  install(FILES ${headers} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/binpick/${layer} COMPONENT dev)
endforeach()
install(EXPORT binpickTargets NAMESPACE binpick:: DESTINATION ${BINPICK_INSTALL_CMAKEDIR}
        COMPONENT dev)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/binpickConfig.cmake.in
  ${PROJECT_BINARY_DIR}/binpickConfig.cmake INSTALL_DESTINATION ${BINPICK_INSTALL_CMAKEDIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/binpickConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/binpickConfig.cmake ${PROJECT_BINARY_DIR}/binpickConfigVersion.cmake
        DESTINATION ${BINPICK_INSTALL_CMAKEDIR} COMPONENT dev)

# --- CPack: binpick_<version>_amd64.deb and binpick-dev_<version>_amd64.deb --------------------
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME binpick)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_VENDOR "binpick")
set(CPACK_PACKAGE_CONTACT "binpick maintainers <binpick@localhost>")
# The first line of each component's description is its Debian synopsis (no
# CPACK_PACKAGE_DESCRIPTION_SUMMARY: CPack would put it in front of both).
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_COMPONENTS_ALL runtime dev)
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
set(CPACK_DEBIAN_RUNTIME_PACKAGE_NAME binpick)
set(CPACK_DEBIAN_RUNTIME_PACKAGE_SHLIBDEPS ON)
# postinst creates the service user with adduser; the rest comes from dpkg-shlibdeps.
set(CPACK_DEBIAN_RUNTIME_PACKAGE_DEPENDS "adduser")
set(CPACK_DEBIAN_RUNTIME_DESCRIPTION
  "robotic bin picking with a fixed 3D camera and a Yaskawa robot
The binpick tool (localize, synthesize, calibrate, teach, demo) and the cell service
(binpick run, a systemd unit with a status page), the controller simulator, example cell
profiles, the demo data and the MotoPlus application sources and INFORM jobs.")
set(CPACK_DEBIAN_RUNTIME_PACKAGE_CONTROL_EXTRA
  ${PROJECT_SOURCE_DIR}/packaging/deb/conffiles ${PROJECT_SOURCE_DIR}/packaging/deb/postinst
  ${PROJECT_SOURCE_DIR}/packaging/deb/prerm ${PROJECT_SOURCE_DIR}/packaging/deb/postrm)
set(CPACK_DEBIAN_DEV_PACKAGE_NAME binpick-dev)
set(CPACK_DEBIAN_DEV_PACKAGE_SHLIBDEPS OFF)
set(CPACK_DEBIAN_DEV_PACKAGE_SECTION libdevel)
set(CPACK_DEBIAN_DEV_PACKAGE_DEPENDS
  "libpcl-dev (>= 1.13), libeigen3-dev, libtbb-dev, libyaml-cpp-dev, nlohmann-json3-dev")
set(CPACK_DEBIAN_DEV_DESCRIPTION
  "binpick localization stages (static libraries, headers, CMake package)
binpick_core, binpick_cloud and binpick_stages for applications that embed the localization pipeline:
find_package(binpick) and link binpick::binpick_stages.")
include(CPack)
