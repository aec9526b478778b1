# service: the HTTP status server (/status, /healthz, /metrics, the status page) and systemd
# notification. Knows nothing of the cell: it serves what it is handed. Uses core (the config
# description), GNU libmicrohttpd (one event loop for every client: a slow one holds a
# descriptor, never a thread), libsystemd.
find_package(PkgConfig REQUIRED)
pkg_check_modules(MHD REQUIRED IMPORTED_TARGET libmicrohttpd)
pkg_check_modules(SYSTEMD IMPORTED_TARGET libsystemd)
binpick_layer(service SOURCES service.cpp status_page.cpp PUBLIC binpick_core
  PRIVATE PkgConfig::MHD)
if(SYSTEMD_FOUND)
  message(STATUS "libsystemd found: sd_notify READY/WATCHDOG enabled")
  target_compile_definitions(binpick_service PRIVATE BINPICK_HAVE_SYSTEMD=1)
  target_link_libraries(binpick_service PRIVATE PkgConfig::SYSTEMD)
endif()
