#ifndef TAACO_SERVICES_CAREGIVER_WEB_STATIC_ASSETS_H_
#define TAACO_SERVICES_CAREGIVER_WEB_STATIC_ASSETS_H_

#include "absl/strings/string_view.h"

namespace taaco {

// One file of the caregiver app (services/caregiver_web/assets), compiled
// into the binary so that the app needs no files or network at run time.
struct StaticAsset {
  absl::string_view path;  // "/app.js"; "/" is index.html
  absl::string_view content_type;
  absl::string_view body;
};

// The asset served at `path`, or null.
const StaticAsset* FindStaticAsset(absl::string_view path);

}  // namespace taaco

#endif  // TAACO_SERVICES_CAREGIVER_WEB_STATIC_ASSETS_H_
