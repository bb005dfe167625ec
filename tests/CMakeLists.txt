# GoogleTest suites mirrored on the source folders, plus end-to-end tests.
foreach(dir core plants storage server client e2e experiments)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt")
    add_subdirectory(${dir})
  endif()
endforeach()

add_test(NAME Layering.ArrowsPointOneWay
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layering_test.sh ${PROJECT_SOURCE_DIR})
