#ifndef TAACO_SERVICES_CONCEPT_SCORING_RATING_PARSER_H_
#define TAACO_SERVICES_CONCEPT_SCORING_RATING_PARSER_H_

#include <optional>

#include "absl/strings/string_view.h"

namespace taaco {

// Reads the 1-10 rating out of an LLM's free-text answer: "7", "7/10",
// "Rating: 7", "**8** out of 10", "I would rate it a 6 because ...".
// Returns nullopt when no rating can be identified with confidence (no
// number in range, or several different candidates and no "x/10" or
// "rating: x" pattern to pick one).
std::optional<int> ParseRating(absl::string_view answer);

}  // namespace taaco

#endif  // TAACO_SERVICES_CONCEPT_SCORING_RATING_PARSER_H_
