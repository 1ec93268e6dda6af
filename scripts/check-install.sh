#!/usr/bin/env bash
# Installs the build into a temporary prefix and builds examples/api/example.c against it
# four ways (pkg-config and find_package(sirvdb), each shared and static); every build
# must compress examples/homer.ply to exactly the bytes of `sirvdb compress` and decode it.
#   scripts/check-install.sh [BUILD_DIR]   (default build)
set -euo pipefail
cd "$(dirname "$0")/.."
build=$(cd "${1:-build}" && pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
prefix=$tmp/prefix
cmake --install "$build" --prefix "$prefix" >/dev/null
mesh=examples/homer.ply
"$prefix/bin/sirvdb" compress "$mesh" "$tmp/cli.sirz" >/dev/null
export PKG_CONFIG_PATH=$prefix/lib/pkgconfig
cc=${CC:-cc}
# pkg-config, shared and static
$cc -std=c11 -Wall -Wextra -Werror examples/api/example.c $(pkg-config --cflags --libs sirvdb) \
  -Wl,-rpath,"$prefix/lib" -o "$tmp/pc-shared"
$cc -std=c11 -Wall -Wextra -Werror examples/api/example.c $(pkg-config --cflags sirvdb) \
  -Wl,-Bstatic -lsirvdb -Wl,-Bdynamic $(pkg-config --static --libs sirvdb | sed 's/-lsirvdb//') -o "$tmp/pc-static"
# find_package(sirvdb), shared and static
for kind in shared static; do
  static=OFF; [ $kind = static ] && static=ON
  cmake -S examples/api -B "$tmp/cm-$kind" -DCMAKE_PREFIX_PATH="$prefix" -DSIRVDB_STATIC=$static \
    -DCMAKE_BUILD_RPATH="$prefix/lib" >/dev/null
  cmake --build "$tmp/cm-$kind" >/dev/null
  cp "$tmp/cm-$kind/example" "$tmp/cm-$kind.bin"
done
for exe in pc-shared pc-static cm-shared.bin cm-static.bin; do
  "$tmp/$exe" "$mesh" "$tmp/$exe.sirz" "$tmp/$exe.ply" >/dev/null
  cmp "$tmp/cli.sirz" "$tmp/$exe.sirz"
  kind=static; if ldd "$tmp/$exe" | grep libsirvdb >/dev/null; then kind=shared; fi
  echo "check-install: $exe ($kind libsirvdb): $(stat -c %s "$tmp/$exe.sirz") bytes, same as the CLI; decoded $(stat -c %s "$tmp/$exe.ply") bytes"
done
