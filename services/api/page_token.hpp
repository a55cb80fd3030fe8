// Opaque page tokens: base64url of (scope, last key) and its HMAC-SHA256 under the database's
// secret. The scope names the listing and its filter ("experiments?state=RUNNING",
// "batches/exp-…"), so a token is honoured only by the listing that issued it; a tampered or
// foreign token is refused (the route answers 400 INVALID_PARAMETER_VALUE). Keys are creation
// sequences (or batch indices): rows inserted later sort after every issued token.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "status/result.hpp"

namespace activesense::api {

std::string make_page_token(std::string_view secret, std::string_view scope, std::int64_t last);
// The last key of the page before; an error naming page_token for anything not issued by
// make_page_token under the same secret and scope.
Result<std::int64_t> read_page_token(std::string_view secret, std::string_view scope,
                                     std::string_view token);

}  // namespace activesense::api
