# GoogleTest suites mirrored on the source folders, plus end-to-end tests.
foreach(dir core plants storage server client e2e experiments)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt")
    add_subdirectory(${dir})
  endif()
endforeach()

add_test(NAME Layering.ArrowsPointOneWay
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layering_test.sh ${PROJECT_SOURCE_DIR})

# cmake --install into a staging root: every piece in place, the installed server starts from the
# installed unit's command line and example configuration.
include(GNUInstallDirs)
add_test(NAME Install.StagedInstallServes
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${PROJECT_BINARY_DIR}
                 ${CMAKE_INSTALL_FULL_BINDIR} ${CMAKE_INSTALL_FULL_LIBDIR}
                 ${CMAKE_INSTALL_FULL_DOCDIR} ${CMAKE_INSTALL_FULL_DATADIR})
set_tests_properties(Install.StagedInstallServes PROPERTIES TIMEOUT 300 LABELS integration)

# The .deb of this build installed with dpkg -i and served as the unit's user (root only; exit 77
# is a skip, with the reason printed).
add_test(NAME Install.DebInstallsAndServes
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/deb_install_test.sh ${PROJECT_BINARY_DIR})
set_tests_properties(Install.DebInstallsAndServes PROPERTIES TIMEOUT 600 LABELS integration
                     SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
