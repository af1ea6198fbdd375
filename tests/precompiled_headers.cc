// The source CMake compiles taaco_test_headers' precompiled headers with
// (tests/CMakeLists.txt); it has no code of its own.
