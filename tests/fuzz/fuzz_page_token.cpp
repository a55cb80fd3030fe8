// libFuzzer target: a page token as a client sends it (?page_token=...). Only tokens made under the
// same secret and scope are honoured; whatever is honoured gives back the key it was made from.
#include <cstdlib>
#include <string_view>

#include "page_token.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view token(reinterpret_cast<const char*>(data), size);
  constexpr std::string_view secret = "fuzz-secret-0123456789abcdef";
  for (std::string_view scope : {"experiments?state=", "batches/exp-1"}) {
    auto last = activesense::api::read_page_token(secret, scope, token);
    if (last &&
        activesense::api::make_page_token(secret, scope, last.value()) != std::string(token))
      std::abort();  // a token accepted that the API never issued
  }
  return 0;
}
