# core/: the math, no I/O. One target per subfolder (one concern each).
foreach(dir base autodiff timeseries nmpc rules fractal model pid)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt")
    add_subdirectory(${dir})
  endif()
endforeach()
