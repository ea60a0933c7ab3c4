//! Property tests: any byte stream is survived, valid frames are recovered from noise, messages
//! round-trip, and corrupted frames are never accepted.

use proptest::prelude::*;
use reconf_protocol::*;

fn finite() -> impl Strategy<Value = f32> {
    -1.0e3f32..1.0e3
}

fn command() -> impl Strategy<Value = Command> {
    prop_oneof![
        Just(Command::Hello),
        Just(Command::Heartbeat),
        Just(Command::Arm),
        Just(Command::AllOff),
        Just(Command::Shutdown),
        Just(Command::Status),
        Just(Command::Abort),
        any::<u8>().prop_map(|channel| Command::MotorStop { channel }),
        (any::<u8>(), finite(), finite())
            .prop_map(|(channel, position_m, speed_m_s)| { Command::MotorMove { channel, position_m, speed_m_s } }),
        (
            any::<u8>(),
            prop_oneof![Just(HeaterMode::Off), Just(HeaterMode::Soften), Just(HeaterMode::Hold)],
            any::<u32>()
        )
            .prop_map(|(channel, mode, lease_ms)| Command::Heater { channel, mode, lease_ms }),
        (
            prop_oneof![Just(Gait::Walk), Just(Gait::Crawl), Just(Gait::Inch)],
            any::<u16>(),
            finite(),
            finite(),
            finite(),
            any::<u8>()
        )
            .prop_map(|(gait, cycles, displacement_m, body_displacement_m, speed_m_s, legs)| Command::Gait(
                GaitParams { gait, cycles, displacement_m, body_displacement_m, speed_m_s, legs }
            )),
        (finite(), finite(), any::<u8>(), finite(), finite()).prop_map(
            |(theta_in_rad, lc_m, heater_channel, heat_s, hold_s)| {
                Command::TuneBistable(TuneParams { theta_in_rad, lc_m, heater_channel, heat_s, hold_s })
            }
        ),
    ]
}

fn request() -> impl Strategy<Value = Request> {
    (any::<u16>(), command()).prop_map(|(seq, command)| Request { seq, command })
}

fn telemetry() -> impl Strategy<Value = Telemetry> {
    (any::<u32>(), any::<u32>(), any::<bool>(), any::<u8>(), finite(), proptest::option::of(finite())).prop_map(
        |(seq, uptime_ms, armed, ch, x, temp)| {
            let motor = MotorTelemetry {
                position_m: x,
                speed_m_s: -x,
                target_m: x * 0.5,
                duty: 0.25,
                state: MotorState::Moving,
            };
            let heater = HeaterTelemetry {
                state: HeaterState::Holding,
                duty: 0.01,
                phase_energy_j: x,
                phase_on_s: 3.0,
                lease_left_ms: uptime_ms,
                temperature_c: temp,
            };
            Telemetry {
                seq,
                uptime_ms,
                armed,
                fault: if armed { None } else { Some(Fault::MotorStall { channel: ch }) },
                motors: [motor; N_MOTORS],
                heaters: [heater; N_HEATERS],
                sequencer: SequencerState::Gait { gait: Gait::Inch, cycle: 3, phase: ch },
                rx_frames: seq,
                rx_bad_frames: uptime_ms,
                rx_dropped_bytes: uptime_ms / 3,
                loop_overruns: uptime_ms / 7,
                homed_mask: (uptime_ms % 32) as u8,
            }
        },
    )
}

fn device_message() -> impl Strategy<Value = DeviceMessage> {
    prop_oneof![
        telemetry().prop_map(DeviceMessage::Telemetry),
        (any::<u16>(), telemetry(), any::<u32>()).prop_map(|(ack, telemetry, host_silence_ms)| {
            DeviceMessage::Reply(Reply { ack, result: Ok(ReplyData::Status(Status { telemetry, host_silence_ms })) })
        }),
        (any::<u16>(), any::<u32>()).prop_map(|(ack, remaining_ms)| {
            DeviceMessage::Reply(Reply { ack, result: Err(CommandError::CoolingDown { remaining_ms }) })
        }),
    ]
}

fn frame_of<M: serde::Serialize>(m: &M) -> Vec<u8> {
    let (buf, n) = encode_to_array(m).expect("every message fits a frame");
    buf[..n].to_vec()
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 512,
        rng_seed: proptest::test_runner::RngSeed::Fixed(1),
        ..ProptestConfig::default()
    })]

    /// Random bytes never panic, and every byte is accounted for by the counters.
    #[test]
    fn random_bytes_are_survived(bytes in proptest::collection::vec(any::<u8>(), 0..4096)) {
        let mut dec = FrameDecoder::<Request>::default();
        let mut ok = 0u32;
        let mut bad = 0u32;
        for b in bytes {
            match dec.push(b) {
                Some(Ok(_)) => ok += 1,
                Some(Err(_)) => bad += 1,
                None => {}
            }
        }
        prop_assert_eq!(dec.stats().frames_ok, ok);
        prop_assert_eq!(dec.stats().frames_bad, bad);
    }

    /// Valid frames interleaved with arbitrary noise are all recovered, in order, and nothing
    /// else is accepted.
    #[test]
    fn frames_survive_noise(
        items in proptest::collection::vec(
            (request(), proptest::collection::vec(any::<u8>(), 0..600)), 1..12)
    ) {
        let mut stream = Vec::new();
        for (req, noise) in &items {
            stream.extend_from_slice(noise);
            stream.extend_from_slice(&frame_of(req));
        }
        let mut dec = FrameDecoder::<Request>::default();
        let got: Vec<Request> = stream.iter().filter_map(|&b| dec.push(b)).filter_map(Result::ok).collect();
        let want: Vec<Request> = items.iter().map(|(r, _)| *r).collect();
        prop_assert_eq!(got, want);
    }

    /// Device messages (the largest ones included) round-trip.
    #[test]
    fn device_messages_round_trip(msg in device_message()) {
        let frame = frame_of(&msg);
        prop_assert!(frame.len() <= MAX_FRAME_LEN);
        let mut dec = FrameDecoder::<DeviceMessage>::default();
        let got: Vec<_> = frame.iter().filter_map(|&b| dec.push(b)).collect();
        prop_assert_eq!(got, vec![Ok(msg)]);
    }

    /// A frame with one byte changed is dropped, never taken for another message.
    #[test]
    fn corrupted_frame_is_never_accepted(req in request(), at in any::<prop::sample::Index>(), xor in 1u8..=255) {
        let mut frame = frame_of(&req);
        let i = 1 + at.index(frame.len() - 2);
        frame[i] ^= xor;
        let mut dec = FrameDecoder::<Request>::default();
        let accepted: Vec<Request> = frame.iter().filter_map(|&b| dec.push(b)).filter_map(Result::ok).collect();
        prop_assert!(accepted.is_empty(), "accepted {:?}", accepted);
        prop_assert!(dec.stats().frames_bad >= 1);
    }

    /// Byte streams split at arbitrary points (partial reads) decode the same.
    #[test]
    fn chunking_does_not_matter(reqs in proptest::collection::vec(request(), 1..8), cut in 1usize..64) {
        let stream: Vec<u8> = reqs.iter().flat_map(frame_of).collect();
        let mut dec = FrameDecoder::<Request>::default();
        let mut got = Vec::new();
        for chunk in stream.chunks(cut) {
            got.extend(chunk.iter().filter_map(|&b| dec.push(b)).filter_map(Result::ok));
        }
        prop_assert_eq!(got, reqs);
    }
}

#[test]
fn worst_case_telemetry_fits() {
    let heater = HeaterTelemetry {
        state: HeaterState::Cooling,
        duty: f32::MAX,
        phase_energy_j: f32::MAX,
        phase_on_s: f32::MAX,
        lease_left_ms: u32::MAX,
        temperature_c: Some(f32::MAX),
    };
    let motor = MotorTelemetry {
        position_m: f32::MAX,
        speed_m_s: f32::MAX,
        target_m: f32::MAX,
        duty: f32::MAX,
        state: MotorState::Holding,
    };
    let telemetry = Telemetry {
        seq: u32::MAX,
        uptime_ms: u32::MAX,
        armed: true,
        fault: Some(Fault::ThermalRunaway { channel: u8::MAX }),
        motors: [motor; N_MOTORS],
        heaters: [heater; N_HEATERS],
        sequencer: SequencerState::Gait { gait: Gait::Walk, cycle: u16::MAX, phase: u8::MAX },
        rx_frames: u32::MAX,
        rx_bad_frames: u32::MAX,
        rx_dropped_bytes: u32::MAX,
        loop_overruns: u32::MAX,
        homed_mask: u8::MAX,
    };
    let msg = DeviceMessage::Reply(Reply {
        ack: u16::MAX,
        result: Ok(ReplyData::Status(Status { telemetry, host_silence_ms: u32::MAX })),
    });
    assert!(encode_to_array(&msg).is_ok());
}
