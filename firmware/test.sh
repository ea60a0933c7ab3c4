#!/usr/bin/env bash
# Firmware checks: installs what is missing (the thumbv7em target, QEMU, a size tool), builds
# the release firmware for the board (target/board) and for the emulator (target/qemu), writes
# the board's .bin/.hex artefacts, prints its flash and RAM sizes, and runs the end-to-end test
# against the emulator build in QEMU.
# Ends with the e2e's "N passed, M failed" line; exits non-zero on any failure.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(dirname "$here")"
export CARGO_TERM_COLOR=never
step() { printf '\n==> firmware: %s\n' "$*"; }

apt_install() {
  local runner=()
  if [ "$(id -u)" != 0 ]; then runner=(sudo); fi
  "${runner[@]}" apt-get update -qq
  DEBIAN_FRONTEND=noninteractive "${runner[@]}" apt-get install -y -qq "$@"
}

step "tools"
rustup target list --installed | grep -q '^thumbv7em-none-eabihf$' || rustup target add thumbv7em-none-eabihf
command -v qemu-system-arm >/dev/null || apt_install qemu-system-arm
if ! command -v arm-none-eabi-size >/dev/null && ! command -v llvm-size >/dev/null; then
  apt_install binutils-arm-none-eabi
fi
size_tool="$(command -v arm-none-eabi-size || command -v llvm-size)"
objcopy_tool="$(command -v arm-none-eabi-objcopy || command -v llvm-objcopy || true)"
qemu-system-arm --version | head -n 1

# The two builds go to separate target folders, so the emulator ELF can never sit where the
# board image is expected (CARGO_TARGET_DIR from the environment is overridden on purpose).
# Only the board build gives the .bin/.hex and the size report; the qemu ELF is for QEMU only.
board_dir="$here/target/board"
qemu_dir="$here/target/qemu"
board_elf="$board_dir/thumbv7em-none-eabihf/release/reconf-firmware"
qemu_elf="$qemu_dir/thumbv7em-none-eabihf/release/reconf-firmware"
board_bin="$board_dir/reconf-firmware.bin"
board_hex="$board_dir/reconf-firmware.hex"

# Artefacts of the old layout (one shared folder) may be the emulator build: remove them so
# no one flashes a stale image.
rm -f "$here/target/reconf-firmware.bin" "$here/target/reconf-firmware.hex" \
  "$here/target/reconf-firmware-board.elf" "$here/target/reconf-firmware-qemu.elf"

step "build: board (release) -> target/board"
(cd "$here" && CARGO_TARGET_DIR="$board_dir" cargo build --release --locked)

step "build: emulator (release, --features qemu) -> target/qemu"
(cd "$here" && CARGO_TARGET_DIR="$qemu_dir" cargo build --release --locked --features qemu)

step "artefacts (board build only)"
rm -f "$board_bin" "$board_hex"
if [ -n "$objcopy_tool" ]; then
  "$objcopy_tool" -O binary "$board_elf" "$board_bin"
  "$objcopy_tool" -O ihex "$board_elf" "$board_hex"
  ls -l "$board_bin" "$board_hex"
else
  echo "no objcopy found: skipping .bin/.hex (the ELF can be flashed with probe-rs)"
fi
echo "board ELF: $board_elf"
echo "qemu ELF (never flash it): $qemu_elf"

step "sizes of the board build (flash = text + data, static RAM = data + bss)"
"$size_tool" "$board_elf" | awk 'NR == 2 { printf "board    flash %6d bytes, static RAM %6d bytes\n", $1 + $2, $2 + $3 }'

step "end-to-end in QEMU (netduinoplus2)"
started=$(date +%s)
(cd "$root" && timeout 240 cargo run --locked --quiet -p reconf-hw --example qemu_e2e -- "$qemu_elf")
echo "firmware e2e wall time: $(( $(date +%s) - started )) s (including the host build)"
