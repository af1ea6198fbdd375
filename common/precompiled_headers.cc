// The source CMake compiles taaco_grpc_headers' precompiled headers with
// (CMakeLists.txt); it has no code of its own.
