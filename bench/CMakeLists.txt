# Google Benchmark programs and the load generator; none of them is run by ctest.
foreach(dir core plants server storage)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt")
    add_subdirectory(${dir})
  endif()
endforeach()
