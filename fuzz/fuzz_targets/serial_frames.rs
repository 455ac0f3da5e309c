//! The serial motor controller's frames (COBS + CRC + postcard), both ways.
#![no_main]
use dcoach_hw::protocol::{DeviceMessage, FrameDecoder, HostMessage};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut host = FrameDecoder::<256>::new();
    let mut dev = FrameDecoder::<256>::new();
    for &b in data {
        let _ = host.feed::<HostMessage>(b);
        let _ = dev.feed::<DeviceMessage>(b);
    }
    let mut body = data.to_vec();
    let _ = dcoach_hw::protocol::decode_frame::<DeviceMessage>(&mut body);
});
