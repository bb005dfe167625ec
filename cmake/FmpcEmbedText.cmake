# cmake -DINPUT=FILE -DOUTPUT=FILE.cc -DSYMBOL=NAME -P FmpcEmbedText.cmake
# Writes FILE's text as `extern const char NAME[]` in namespace fmpc (one raw string literal), so
# that a file a program serves (the operator page) is edited as itself and shipped inside the
# binary. OUTPUT is rewritten only when its content changes.
file(READ "${INPUT}" _text)
string(FIND "${_text}" ")FMPC_EMBED" _clash)
if(NOT _clash EQUAL -1)
  message(FATAL_ERROR "${INPUT} contains the raw-string delimiter )FMPC_EMBED")
endif()
set(_cc "// Generated from ${INPUT} by cmake/FmpcEmbedText.cmake; edit that file.\n")
string(APPEND _cc "namespace fmpc {\nextern const char ${SYMBOL}[];\n")
string(APPEND _cc "const char ${SYMBOL}[] = R\"FMPC_EMBED(${_text})FMPC_EMBED\";\n")
string(APPEND _cc "}  // namespace fmpc\n")
file(WRITE "${OUTPUT}.tmp" "${_cc}")
file(COPY_FILE "${OUTPUT}.tmp" "${OUTPUT}" ONLY_IF_DIFFERENT)
file(REMOVE "${OUTPUT}.tmp")
