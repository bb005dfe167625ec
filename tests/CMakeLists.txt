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
