# The Debian package (CPack DEB): `scripts/package.sh`, or `cpack -G DEB` in build/.
# seamtrack_<PROJECT_VERSION>_amd64.deb holds the two product binaries, the
# configuration (a conffile), the systemd unit and the docs; the maintainer scripts
# in packaging/debian/ create the `seamtrack` system user and /var/lib/seamtrack,
# enable the unit and start it only when the configuration validates.
# Checked by the CTest tests integration.deb_package (the .deb, lintian) and
# integration.deb_install (the maintainer scripts under dpkg), in tests/package/.
set(_deb ${CMAKE_CURRENT_LIST_DIR}/debian)

# The packaged files. Only the product binaries: tests, benches and the test-only
# seamtrackd_stall_test_bin stay out. The project's libraries are static, so the
# binaries need nothing from the build tree (no RPATH).
install(TARGETS seamtrackd seamtrack RUNTIME DESTINATION bin)
# Debian's hardening for the two shipped binaries: bind every symbol at start so
# the GOT can be read-only (RELRO and PIE are the compiler's defaults already).
set_property(TARGET seamtrackd seamtrack APPEND PROPERTY LINK_OPTIONS -Wl,-z,now)
install(FILES ${PROJECT_SOURCE_DIR}/deploy/seamtrack.yaml DESTINATION /etc/seamtrack)
# Debian 12 keeps units in /lib/systemd/system (debhelper's place on bookworm).
install(FILES ${PROJECT_SOURCE_DIR}/deploy/seamtrackd.service DESTINATION /lib/systemd/system)
install(FILES ${_deb}/copyright DESTINATION share/doc/seamtrack)
install(FILES ${PROJECT_SOURCE_DIR}/deploy/README.md DESTINATION share/doc/seamtrack)
install(FILES ${PROJECT_SOURCE_DIR}/docs/operations.md ${PROJECT_SOURCE_DIR}/docs/registers.md
        DESTINATION share/doc/seamtrack)
install(FILES ${PROJECT_SOURCE_DIR}/deploy/prometheus.yml ${PROJECT_SOURCE_DIR}/deploy/alerts.yml
              ${PROJECT_SOURCE_DIR}/deploy/grafana-dashboard.json
        DESTINATION share/doc/seamtrack/examples)

# Debian compresses the changelog and man pages; gzip -n: no name or timestamp
# in the header, the same bytes every build. Done at configure time (they are
# re-made when the source file changes).
file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/packaging)
function(seamtrack_deb_gzip src dest_dir)
  get_filename_component(_name ${src} NAME)
  set(_gz ${CMAKE_BINARY_DIR}/packaging/${_name}.gz)
  execute_process(COMMAND gzip -n -9 -c ${src} OUTPUT_FILE ${_gz} RESULT_VARIABLE _rc)
  if(NOT _rc EQUAL 0)
    message(FATAL_ERROR "gzip ${src} failed: ${_rc}")
  endif()
  set_property(DIRECTORY ${PROJECT_SOURCE_DIR} APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${src})
  install(FILES ${_gz} DESTINATION ${dest_dir})
endfunction()

# The changelog: its newest entry must be this version (a release adds an entry
# to packaging/debian/changelog). The version has no Debian revision ("0.1.0", a
# native package), so Debian policy names it changelog.gz.
file(STRINGS ${_deb}/changelog _deb_changelog_head LIMIT_COUNT 1)
if(NOT _deb_changelog_head MATCHES "^seamtrack \\(${PROJECT_VERSION}\\) ")
  message(FATAL_ERROR "packaging/debian/changelog: the newest entry is \"${_deb_changelog_head}\", "
                      "not seamtrack (${PROJECT_VERSION}): add an entry for the project version")
endif()
seamtrack_deb_gzip(${_deb}/changelog share/doc/seamtrack)
# Man pages: what each program is, its files, where the full documentation is;
# the flags themselves are in --help (one list, no copy to drift).
seamtrack_deb_gzip(${CMAKE_CURRENT_LIST_DIR}/man/seamtrackd.8 share/man/man8)
seamtrack_deb_gzip(${CMAKE_CURRENT_LIST_DIR}/man/seamtrack.1 share/man/man1)

set(SEAMTRACK_DEB_MAINTAINER "seamtrack maintainers <maintainers@users.noreply.seamtrack.example>"
    CACHE STRING "Maintainer field of the Debian package")

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME seamtrack)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT ${SEAMTRACK_DEB_MAINTAINER})
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_STRIP_FILES ON)
set(CPACK_INSTALL_DEFAULT_DIRECTORY_PERMISSIONS
    OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)  # seamtrack_0.1.0_amd64.deb
set(CPACK_DEBIAN_PACKAGE_MAINTAINER ${SEAMTRACK_DEB_MAINTAINER})
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
# Synopsis, then the extended description (CPack indents the lines).
set(CPACK_DEBIAN_PACKAGE_DESCRIPTION "seam-tracking vision service for a plate-cutting robot
seamtrackd grabs frames from a GigE Vision camera looking down at a steel
plate, finds the scribed calibration line and the groove in each frame and
hands the lateral offsets at the torch, with a confidence per line, to the
robot's PLC over Modbus TCP. It serves Prometheus metrics, a snapshot, a
status document and a live page over HTTP, and runs under systemd with a
watchdog. The seamtrack command evaluates the engine on datasets and serves
a simulated camera.")
# The libraries' packages from dpkg-shlibdeps (package dpkg-dev), plus what the
# maintainer scripts call: adduser, deb-systemd-helper/-invoke.
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "adduser, init-system-helpers (>= 1.54~)")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${_deb}/conffiles ${_deb}/postinst ${_deb}/prerm ${_deb}/postrm)
# 0755 for the scripts, 0644 for conffiles (lintian checks both).
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)
