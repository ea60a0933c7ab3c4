//! Feeds arbitrary bytes to both frame decoders. Nothing may panic; every message decoded
//! must encode again to a frame that decodes to one message encoding to the same bytes
//! (bytes, not `==`, so that NaN set-points compare); and the counters must account for
//! every frame seen.
#![no_main]

use libfuzzer_sys::fuzz_target;
use reconf_protocol::{DeviceMessage, FrameDecoder, Request, encode_to_array};

fn check<M>(data: &[u8])
where
    M: serde::de::DeserializeOwned + serde::Serialize,
{
    let mut decoder = FrameDecoder::<M>::default();
    let (mut ok, mut bad) = (0u32, 0u32);
    for &byte in data {
        match decoder.push(byte) {
            Some(Ok(message)) => {
                ok += 1;
                let (frame, n) = encode_to_array(&message).expect("a decoded message fits a frame");
                let mut again = FrameDecoder::<M>::default();
                let decoded: Vec<M> = frame[..n].iter().filter_map(|&b| again.push(b)).filter_map(Result::ok).collect();
                assert_eq!(decoded.len(), 1);
                let (frame2, n2) = encode_to_array(&decoded[0]).expect("fits");
                assert_eq!(frame[..n], frame2[..n2]);
            }
            Some(Err(_)) => bad += 1,
            None => {}
        }
    }
    assert_eq!(decoder.stats().frames_ok, ok);
    assert_eq!(decoder.stats().frames_bad, bad);
}

fuzz_target!(|data: &[u8]| {
    check::<Request>(data);
    check::<DeviceMessage>(data);
});
