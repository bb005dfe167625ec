#include "server/quoted.h"

#include <algorithm>

#include "absl/strings/str_cat.h"

namespace fmpc {

absl::string_view CutAtUtf8Boundary(absl::string_view text, std::size_t max_bytes) {
  if (text.size() <= max_bytes) return text;
  std::size_t cut = max_bytes;
  // Step back over continuation bytes (10xxxxxx) so no character is split.
  while (cut > 0 && (static_cast<unsigned char>(text[cut]) & 0xC0) == 0x80) --cut;
  return text.substr(0, cut);
}

std::string Quoted(absl::string_view client_text) {
  const absl::string_view shown = CutAtUtf8Boundary(client_text, kMaxQuotedBytes);
  std::string out = "'";
  for (char c : shown) {
    const auto byte = static_cast<unsigned char>(c);
    if (byte < 0x20 || byte == 0x7f) {
      absl::StrAppend(&out, "\\x", absl::Hex(byte, absl::kZeroPad2));
    } else {
      out.push_back(c);
    }
  }
  out.push_back('\'');
  if (shown.size() < client_text.size()) {
    absl::StrAppend(&out, "… (", client_text.size(), " bytes)");
  }
  return out;
}

}  // namespace fmpc
