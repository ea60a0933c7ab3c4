#!/usr/bin/env bash
# Firmware checks: installs what is missing (the thumbv7em target, QEMU, a size tool), builds
# the release firmware for the board and for the emulator, writes .bin/.hex artefacts, prints
# flash and RAM sizes, and runs the end-to-end test against the emulator build in QEMU.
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

# Both builds share the firmware's own target folder (whatever CARGO_TARGET_DIR says; only the
# firmware crate differs between them), so each ELF is copied aside before the other replaces it.
elf="$here/target/thumbv7em-none-eabihf/release/reconf-firmware"
board_elf="$here/target/reconf-firmware-board.elf"
qemu_elf="$here/target/reconf-firmware-qemu.elf"

step "build: board (release)"
(cd "$here" && CARGO_TARGET_DIR="$here/target" cargo build --release --locked)
cp "$elf" "$board_elf"

step "build: emulator (release, --features qemu)"
(cd "$here" && CARGO_TARGET_DIR="$here/target" cargo build --release --locked --features qemu)
cp "$elf" "$qemu_elf"

step "artefacts"
if [ -n "$objcopy_tool" ]; then
  "$objcopy_tool" -O binary "$board_elf" "$here/target/reconf-firmware.bin"
  "$objcopy_tool" -O ihex "$board_elf" "$here/target/reconf-firmware.hex"
  ls -l "$here/target/reconf-firmware.bin" "$here/target/reconf-firmware.hex"
else
  echo "no objcopy found: skipping .bin/.hex (the ELF can be flashed with probe-rs)"
fi

step "sizes (flash = text + data, static RAM = data + bss)"
report_size() {
  "$size_tool" "$2" | awk -v name="$1" 'NR == 2 { printf "%-8s flash %6d bytes, static RAM %6d bytes\n", name, $1 + $2, $2 + $3 }'
}
report_size board "$board_elf"
report_size qemu "$qemu_elf"

step "end-to-end in QEMU (netduinoplus2)"
started=$(date +%s)
(cd "$root" && timeout 240 cargo run --locked --quiet -p reconf-hw --example qemu_e2e -- "$qemu_elf")
echo "firmware e2e wall time: $(( $(date +%s) - started )) s (including the host build)"
