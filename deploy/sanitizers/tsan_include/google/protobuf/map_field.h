// TSan builds only: cmake/FmpcHelpers.cmake puts deploy/sanitizers/tsan_include ahead of the
// system headers when FMPC_SANITIZE=thread, so every #include <google/protobuf/map_field.h>
// lands here first.
//
// Debian's libprotobuf 3.21 is built without TSan, but its map_field.h gives MapFieldBase two
// extra members (seq1_, seq2_: a TSan-only access checker) when __SANITIZE_THREAD__ is defined.
// TSan-built code and the library then disagree on the layout of every message with a map
// field: a google::protobuf::Struct filled by the library's JsonStringToMessage segfaulted when
// test code read its fields (fmpc_bench_integration_test and fmpc_bench_load_mix_test). This
// reads the header as the library was compiled. Its own includes come first, with the macro
// still defined, so that only map_field.h's body sees it undefined.
#ifndef FMPC_TSAN_INCLUDE_GOOGLE_PROTOBUF_MAP_FIELD_H_
#define FMPC_TSAN_INCLUDE_GOOGLE_PROTOBUF_MAP_FIELD_H_

#include <atomic>
#include <functional>

#include <google/protobuf/arena.h>
#include <google/protobuf/descriptor.h>
#include <google/protobuf/generated_message_reflection.h>
#include <google/protobuf/generated_message_util.h>
#include <google/protobuf/map_entry.h>
#include <google/protobuf/map_field_lite.h>
#include <google/protobuf/map_type_handler.h>
#include <google/protobuf/message.h>
#include <google/protobuf/port.h>
#include <google/protobuf/repeated_field.h>
#include <google/protobuf/stubs/mutex.h>
#include <google/protobuf/unknown_field_set.h>

#pragma push_macro("__SANITIZE_THREAD__")
#undef __SANITIZE_THREAD__
#include_next <google/protobuf/map_field.h>
#pragma pop_macro("__SANITIZE_THREAD__")

#endif  // FMPC_TSAN_INCLUDE_GOOGLE_PROTOBUF_MAP_FIELD_H_
