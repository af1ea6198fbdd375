add_subdirectory(eval)
add_subdirectory(demo)
