//! IMU bring-up: checks WHO_AM_I, starts the LSM6DSO at 104 Hz (±16 g, ±2000 dps) with
//! FIFO timestamps, and logs one sample, the measured rate and the gravity magnitude
//! every second. Lie the board flat: |acc| should read about 1 g.
//!
//! Wiring: `src/board.rs` (SPIM2: SCK P0.26, MOSI P0.27, MISO P0.06, CS P0.08,
//! INT1 P0.07). Run: `cargo run --release --example imu_bringup`.
#![no_std]
#![no_main]

use defmt::{info, warn};
use embassy_executor::Spawner;
use embassy_nrf::gpio::{Input, Level, Output, OutputDrive, Pull};
use embassy_nrf::{bind_interrupts, peripherals, spim};
use uip_firmware::board::Board;
use uip_firmware::lsm6ds::{Config, Lsm6ds};
use uip_node::ImuReading;
use uip_proto::AccelRange;
use {defmt_rtt as _, nrf_mpsl as _, panic_probe as _};

bind_interrupts!(struct Irqs {
    SPI2 => spim::InterruptHandler<peripherals::SPI2>;
});

#[embassy_executor::main]
async fn main(_spawner: Spawner) {
    let i = Board::split(embassy_nrf::init(Default::default())).imu;
    let mut cfg = spim::Config::default();
    cfg.frequency = spim::Frequency::M8;
    cfg.mode = spim::MODE_3;
    let spi = spim::Spim::new(i.spim, Irqs, i.sck, i.miso, i.mosi, cfg);
    let mut imu = Lsm6ds::new(spi, Output::new(i.cs, Level::High, OutputDrive::Standard));
    let mut int1 = Input::new(i.int1, Pull::Down);
    let config = Config::default();
    match imu.init(&config).await {
        Ok(chip) => info!("found {}", chip),
        Err(e) => {
            warn!("IMU init failed: {}", e);
            return;
        }
    }
    let g_per_lsb = AccelRange::G16.mps2_per_lsb() / uip_proto::STANDARD_GRAVITY_MPS2;
    let mut buf = [ImuReading::default(); 8];
    let (mut count, mut first_t, mut last) = (0u32, None, ImuReading::default());
    loop {
        int1.wait_for_high().await;
        let read = match imu.read_fifo(&mut buf).await {
            Ok(r) => r,
            Err(e) => {
                warn!("FIFO read failed: {}", e);
                continue;
            }
        };
        if read.overflow {
            warn!("FIFO overflow");
        }
        for s in &buf[..read.samples] {
            first_t.get_or_insert(s.t_us);
            count += 1;
            last = *s;
        }
        let t0 = first_t.unwrap_or(0);
        let span_us = last.t_us.wrapping_sub(t0);
        if span_us >= 1_000_000 {
            let rate = (count - 1) as f64 * 1e6 / span_us as f64;
            let a = last.acc.map(|v| v as f64 * g_per_lsb);
            let norm = libm_sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
            info!("t={} us acc={} gyr={} rate={} Hz |acc|={} g", last.t_us, last.acc, last.gyr, rate, norm);
            (count, first_t) = (0, None);
        }
    }
}

/// Square root by Newton's method (no libm in core).
fn libm_sqrt(x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let mut r = x.max(1.0);
    for _ in 0..30 {
        r = 0.5 * (r + x / r);
    }
    r
}
