//! Puts `memory.x` where the linker (cortex-m-rt's `link.x`) finds it, passes the board's
//! crystal frequency to the firmware, and keeps the emulator build out of the board's folder.
use std::{env, fs, path::PathBuf};

/// The board's HSE crystal (Hz) unless `RECONF_HSE_HZ` says otherwise.
const DEFAULT_HSE_HZ: u32 = 8_000_000;

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::copy("memory.x", out.join("memory.x")).expect("copy memory.x");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=build.rs");

    // The qemu image must never be where the README tells people to flash from.
    let qemu = env::var_os("CARGO_FEATURE_QEMU").is_some();
    let out_str = out.to_string_lossy().replace('\\', "/");
    if qemu && out_str.contains("/target/board/") {
        fail(
            "the `qemu` feature must not be built into target/board (the board image's folder); use `cargo build-qemu`",
        );
    }

    println!("cargo:rerun-if-env-changed=RECONF_HSE_HZ");
    let hse_hz = match env::var("RECONF_HSE_HZ") {
        Ok(s) => {
            s.trim().replace('_', "").parse::<u32>().unwrap_or_else(|_| fail("RECONF_HSE_HZ: not a whole number of Hz"))
        }
        Err(_) => DEFAULT_HSE_HZ,
    };
    if !(4_000_000..=26_000_000).contains(&hse_hz) {
        fail("RECONF_HSE_HZ: the STM32F405's crystal oscillator takes 4 to 26 MHz");
    }
    if !pll_reaches_168_mhz(hse_hz) {
        fail("RECONF_HSE_HZ: the PLL cannot make exactly 168 MHz from this crystal");
    }
    println!("cargo:rustc-env=RECONF_HSE_HZ={hse_hz}");
}

/// Whether the HAL's PLL search (VCO input 1..2 MHz from an integer divider M, VCO 336 MHz,
/// P = 2) lands exactly on 168 MHz, as the SysTick and UART timing assume.
fn pll_reaches_168_mhz(hse_hz: u32) -> bool {
    let m_min = hse_hz.div_ceil(2_000_000);
    let m_max = hse_hz / 1_000_000;
    (m_min..=m_max).any(|m| hse_hz.is_multiple_of(m) && 336_000_000u32.is_multiple_of(hse_hz / m))
}

fn fail(message: &str) -> ! {
    eprintln!("error: {message}");
    std::process::exit(1);
}
