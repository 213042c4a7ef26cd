# Every sub-folder with a CMakeLists.txt is a component of this folder; each decides itself
# whether it builds for the host, for the Cortex-M4F tree, or both (MROBS_HOST).
file(GLOB _children LIST_DIRECTORIES true RELATIVE "${CMAKE_CURRENT_SOURCE_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/*")
list(SORT _children)
foreach(_child IN LISTS _children)
  if(IS_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}/${_child}" AND EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${_child}/CMakeLists.txt")
    add_subdirectory(${_child})
  endif()
endforeach()
