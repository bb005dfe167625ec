# `cmake --install BUILD [--prefix P]` (or DESTDIR=… for a staging root): the executables, the
# systemd unit (its ExecStart pointing at the installed fmpc-server), the example configuration,
# the model specs and the documentation. `cpack -G DEB` (in the build directory) makes the same
# install a Debian package under /usr, with maintainer scripts from deploy/debian/.
include(GNUInstallDirs)

install(TARGETS fmpc-server fmpc fmpc-plant RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
if(TARGET fmpc-bench)
  install(TARGETS fmpc-bench RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

# The unit in deploy/ names /usr/local/bin; the installed one names the bindir of the prefix in
# force when it is installed (not when configured): `cmake --install --prefix P` and the .deb's
# /usr both get a unit that runs the binary they install.
install(CODE "
  file(READ \"${PROJECT_SOURCE_DIR}/deploy/fmpc-server.service\" _unit)
  string(REPLACE \"/usr/local/bin/fmpc-server\"
         \"\${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_BINDIR}/fmpc-server\" _unit \"\${_unit}\")
  file(WRITE \"${PROJECT_BINARY_DIR}/install/fmpc-server.service\" \"\${_unit}\")
")
install(FILES "${PROJECT_BINARY_DIR}/install/fmpc-server.service"
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/systemd/system)

install(FILES deploy/fmpc-server.example.toml DESTINATION ${CMAKE_INSTALL_DOCDIR}/examples)
install(DIRECTORY deploy/models/ DESTINATION ${CMAKE_INSTALL_DATADIR}/fmpc/models)
install(FILES README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(DIRECTORY docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR} PATTERN "results" EXCLUDE)

# The Debian package: the install above under /usr, stripped, its library dependencies found by
# dpkg-shlibdeps; deploy/debian/postinst creates the fmpc user, its state and token directories
# and /etc/fmpc/fmpc-server.toml from the example, and leaves the service disabled until tokens
# are in place.
set(CPACK_GENERATOR "DEB")
set(CPACK_PACKAGE_NAME "fractal-mpc")
set(CPACK_PACKAGE_VERSION "${PROJECT_VERSION}")
set(CPACK_PACKAGE_CONTACT "fractal-mpc maintainers <fmpc@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
    "fractal rule-based plant models and nonlinear MPC served over gRPC")
set(CPACK_PACKAGING_INSTALL_PREFIX "/usr")
set(CPACK_STRIP_FILES ON)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION "science")
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "passwd")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    "${PROJECT_SOURCE_DIR}/deploy/debian/postinst;${PROJECT_SOURCE_DIR}/deploy/debian/prerm;"
    "${PROJECT_SOURCE_DIR}/deploy/debian/postrm")
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)
