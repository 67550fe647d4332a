#!/usr/bin/env bash
# Installs the built desktop program for the current user (no root needed):
#   the program folder      -> ~/.local/opt/barnlab
#   a `barnlab` command     -> ~/.local/bin/barnlab
#   the menu entry          -> ~/.local/share/applications/barnlab.desktop
#   the icon                -> ~/.local/share/icons/hicolor/256x256/apps/barnlab.png
# Usage: install_desktop.sh [BUILT_FOLDER]   (default: the folder this script lies in when it holds the
#        program, as in the shipped build, else dist/barnlab of this checkout)
#        install_desktop.sh --uninstall
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
data=${XDG_DATA_HOME:-$HOME/.local/share}
opt=$HOME/.local/opt/barnlab
bin=$HOME/.local/bin/barnlab
entry=$data/applications/barnlab.desktop
icon=$data/icons/hicolor/256x256/apps/barnlab.png

refresh() {  # the menu cache, where the desktop has the tool (the entry names its icon by path: no icon cache)
  if command -v update-desktop-database >/dev/null; then update-desktop-database -q "$data/applications" || true; fi
}

if [ "${1:-}" = --uninstall ]; then
  rm -rf "$opt"
  rm -f "$bin" "$entry" "$icon"
  refresh
  echo "barnlab removed (your projects, settings and models are kept)"
  exit 0
fi

if [ $# -ge 1 ]; then src=$1; elif [ -x "$here/barnlab" ]; then src=$here; else src=$here/../dist/barnlab; fi
src=$(cd "$src" && pwd)
[ -x "$src/barnlab" ] || { echo "install_desktop.sh: no built program in $src (run packaging/build.sh)" >&2; exit 1; }
[ "$src" != "$opt" ] || { echo "install_desktop.sh: $src is already the installed copy" >&2; exit 1; }
# build.sh puts the menu entry and the icon beside the program; a checkout has them in packaging/ and assets/.
desktop_file=$src/barnlab.desktop
[ -f "$desktop_file" ] || desktop_file=$here/barnlab.desktop
png=$src/barnlab.png
[ -f "$png" ] || png=$here/../assets/barnlab.png

# Copy into a fresh folder, then swap it in, so a failed copy leaves the old install working.
mkdir -p "$(dirname "$opt")" "$(dirname "$bin")" "$(dirname "$entry")" "$(dirname "$icon")"
rm -rf "$opt.new"
cp -a "$src" "$opt.new"
rm -rf "$opt"
mv "$opt.new" "$opt"
ln -sfn "$opt/barnlab" "$bin"
install -m 644 "$png" "$icon"
sed -e "s|^Exec=barnlab|Exec=\"$opt/barnlab\"|" -e "s|^Icon=.*|Icon=$icon|" "$desktop_file" > "$entry.tmp"
mv "$entry.tmp" "$entry"
refresh
echo "barnlab installed in $opt; start it from the applications menu or with $bin"
case ":$PATH:" in *":$HOME/.local/bin:"*) ;; *) echo "(add ~/.local/bin to PATH to type just 'barnlab')";; esac
