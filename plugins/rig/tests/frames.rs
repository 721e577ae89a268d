//! Frames byte for byte against the vectors of EPOS.md §1.4.

use equifinal_rig::protocol::crc::XMODEM;
use equifinal_rig::protocol::objects::{self, Kind};
use equifinal_rig::protocol::{Frame, FrameError, crc_words, hex};

fn bytes(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .map(|h| u8::from_str_radix(h, 16).unwrap())
        .collect()
}

#[test]
fn xmodem_check_value_is_0x31c3() {
    assert_eq!(XMODEM.checksum(b"123456789"), 0x31C3);
}

#[test]
fn maxon_epos4_read_object_request() {
    // EPOS4 Communication Guide §2.2.9: ReadObject (OpCode 0x60): node 1, index 0x30B0, subindex 0.
    let f = Frame::from_bytes(0x60, &bytes("01 B0 30 00"));
    assert_eq!(f.data, vec![0xB001, 0x0030]);
    assert_eq!(crc_words(&[0x0260, 0xB001, 0x0030]), 0x622E);
    assert_eq!(f.crc_usb(), 0x622E);
    assert_eq!(f.encode_usb(), bytes("90 02 60 02 01 B0 30 00 2E 62"));
    assert_eq!(
        Frame::decode_usb(&bytes("90 02 60 02 01 B0 30 00 2E 62")),
        Ok(f)
    );
}

#[test]
fn maxon_epos4_answer_with_a_stuffed_dle() {
    let wire = bytes("90 02 00 04 00 00 00 00 01 90 90 00 00 9A 5C");
    let f = Frame::decode_usb(&wire).expect("decodes");
    assert_eq!(f.opcode, 0x00);
    assert_eq!(f.data, vec![0, 0, 0x9001, 0]);
    assert_eq!(f.crc_usb(), 0x5C9A);
    assert_eq!(f.encode_usb(), wire);
    assert_eq!(f, Frame::read_answer(0, 0x9001));
}

#[test]
fn epos2_rs232_frames_computed_in_epos_md() {
    let cases: [(Frame, u16, &str); 6] = [
        (
            Frame::read_object(0x6041, 0, 1),
            0xF0AB,
            "10 01 41 60 00 01 AB F0",
        ),
        (
            Frame::read_object(0x6064, 0, 1),
            0x9D9D,
            "10 01 64 60 00 01 9D 9D",
        ),
        (
            Frame::write_object(0x6060, 0, 1, Kind::I8.encode(-3)),
            0x0C96,
            "11 03 60 60 00 01 FD 00 00 00 96 0C",
        ),
        (
            Frame::write_object(0x6040, 0, 1, 0x000F),
            0xEF52,
            "11 03 40 60 00 01 0F 00 00 00 52 EF",
        ),
        (
            Frame::write_object(0x2030, 0, 1, Kind::I16.encode(500)),
            0xF8F4,
            "11 03 30 20 00 01 F4 01 00 00 F4 F8",
        ),
        (
            Frame::write_object(0x2030, 0, 1, Kind::I16.encode(-500)),
            0xE4AB,
            "11 03 30 20 00 01 0C FE FF FF AB E4",
        ),
    ];
    for (frame, crc, wire) in cases {
        assert_eq!(frame.crc_rs232(), crc, "{}", frame.describe());
        assert_eq!(hex(&frame.encode_rs232()), wire, "{}", frame.describe());
        let w = bytes(wire);
        assert_eq!(Frame::decode_rs232(w[0], &w[1..]), Ok(frame));
    }
}

#[test]
fn epos2_usb_frames_computed_in_epos_md() {
    let read = Frame::read_object(0x6041, 0, 1);
    assert_eq!(read.crc_usb(), 0xCF64);
    assert_eq!(hex(&read.encode_usb()), "90 02 10 02 41 60 00 01 64 CF");
    let write = Frame::write_object(0x2030, 0, 1, Kind::I16.encode(500));
    assert_eq!(write.crc_usb(), 0x3B8B);
    assert_eq!(
        hex(&write.encode_usb()),
        "90 02 11 04 30 20 00 01 F4 01 00 00 8B 3B"
    );
}

#[test]
fn ccitt_false_crc_is_rejected() {
    // The RS232 ReadObject 0x6041 frame with the CCITT-FALSE CRC 0xFEBB.
    let wire = bytes("10 01 41 60 00 01 BB FE");
    assert_eq!(
        Frame::decode_rs232(wire[0], &wire[1..]),
        Err(FrameError::BadCrc {
            received: 0xFEBB,
            computed: 0xF0AB
        })
    );
}

#[test]
fn the_driver_writes_current_mode_and_limits_as_documented() {
    assert_eq!(objects::CURRENT_MODE, -3);
    assert_eq!(
        hex(&Frame::write_object(0x6410, 2, 1, Kind::U16.encode(2000)).encode_rs232()[..10]),
        "11 03 10 64 02 01 D0 07 00 00"
    );
}
