# `cmake --install BUILD [--prefix P]` (or DESTDIR=… for a staging root): the executables, the
# systemd unit (its ExecStart pointing at the installed fmpc-server), the example configuration,
# the model specs and the documentation.
include(GNUInstallDirs)

install(TARGETS fmpc-server fmpc fmpc-plant RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
if(TARGET fmpc-bench)
  install(TARGETS fmpc-bench RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

# The unit in deploy/ names /usr/local/bin; the installed one names this install's bindir.
file(READ "${PROJECT_SOURCE_DIR}/deploy/fmpc-server.service" _unit)
string(REPLACE "/usr/local/bin/fmpc-server" "${CMAKE_INSTALL_FULL_BINDIR}/fmpc-server" _unit
       "${_unit}")
file(WRITE "${PROJECT_BINARY_DIR}/install/fmpc-server.service" "${_unit}")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             "${PROJECT_SOURCE_DIR}/deploy/fmpc-server.service")
install(FILES "${PROJECT_BINARY_DIR}/install/fmpc-server.service"
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/systemd/system)

install(FILES deploy/fmpc-server.example.toml DESTINATION ${CMAKE_INSTALL_DOCDIR}/examples)
install(DIRECTORY deploy/models/ DESTINATION ${CMAKE_INSTALL_DATADIR}/fmpc/models)
install(FILES README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(DIRECTORY docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR} PATTERN "results" EXCLUDE)
