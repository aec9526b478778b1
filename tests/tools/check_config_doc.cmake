# Fails when docs/configuration.md differs from what `binpick config --markdown` prints now.
# -D BIN=path/to/binpick -D HEAD=docs/configuration.head.md -D DOC=docs/configuration.md
execute_process(COMMAND ${BIN} config --markdown OUTPUT_VARIABLE table RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "binpick config --markdown failed (${rc})")
endif()
file(READ ${HEAD} head)
file(READ ${DOC} doc)
if(NOT doc STREQUAL "${head}${table}")
  message(FATAL_ERROR "docs/configuration.md is stale: run scripts/gen_config_doc.sh")
endif()
