#ifndef TAACO_COMMON_UTIL_LOOPBACK_ADDRESS_H_
#define TAACO_COMMON_UTIL_LOOPBACK_ADDRESS_H_

#include <string>

namespace taaco {

// Whether `listen` ("HOST:PORT") binds only the loopback interface:
// 127.0.0.0/8, [::1] or localhost. Servers without TLS listen only there.
bool IsLoopbackAddress(const std::string& listen);

}  // namespace taaco

#endif  // TAACO_COMMON_UTIL_LOOPBACK_ADDRESS_H_
