include(GoogleTest)

# taaco_test(<name> <sources...> LIBS <libs...>)
function(taaco_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  gtest_discover_tests(${name}
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
    PROPERTIES ENVIRONMENT "TAACO_BIN_DIR=${PROJECT_BINARY_DIR}/bin"
    DISCOVERY_TIMEOUT 60)
endfunction()

taaco_test(gradient_check_test SOURCES core/gradient_check_test.cc LIBS taaco_core)
add_library(taaco_test_support STATIC core/synthetic_user.cc)
target_include_directories(taaco_test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(taaco_test_support PUBLIC taaco_core)

taaco_test(taaco_model_test SOURCES core/taaco_model_test.cc
  LIBS taaco_core taaco_test_support)
