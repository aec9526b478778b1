#!/usr/bin/env bash
# Regenerates docs/configuration.md from the config definitions (`binpick config --markdown`).
# The test Docs.ConfigurationReferenceIsCurrent fails when the file is stale.
#   scripts/gen_config_doc.sh [path/to/binpick]
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${1:-build/tools/binpick}"
{
  cat docs/configuration.head.md
  "$bin" config --markdown
} > docs/configuration.md
echo "wrote docs/configuration.md"
