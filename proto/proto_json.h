// The one way the project prints a message as JSON (proto3 JSON mapping): field names as in the
// .proto files (snake_case), every field printed, defaults included, so that scripts reading the
// CLI's --json, the DCS bridge's lines or the operator page's gateway always find a key.
#ifndef FMPC_PROTO_PROTO_JSON_H_
#define FMPC_PROTO_PROTO_JSON_H_

#include <google/protobuf/message.h>

#include <string>

namespace fmpc {

enum class JsonLayout { kOneLine, kIndented };

std::string ToProtoJson(const google::protobuf::Message& message,
                        JsonLayout layout = JsonLayout::kOneLine);

}  // namespace fmpc

#endif  // FMPC_PROTO_PROTO_JSON_H_
