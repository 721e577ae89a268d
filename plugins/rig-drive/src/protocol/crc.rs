//! The EPOS frame checksum: CRC-16/XMODEM over 16-bit words, each word fed
//! high byte first (EPOS.md §1.3).
//!
//! Maxon's reference routine ("CalcFieldCRC") runs poly 0x1021 from 0 over
//! `[header word, data words…, 0x0000]`. Feeding the words' big-endian bytes
//! to the direct (non-augmented) XMODEM algorithm gives the same value
//! without the trailing zero word.

use crc::{CRC_16_XMODEM, Crc};

/// The catalogued CRC-16/XMODEM (poly 0x1021, init 0, no reflection, xorout 0).
pub const XMODEM: Crc<u16> = Crc::<u16>::new(&CRC_16_XMODEM);

/// The EPOS checksum of `words`, each word fed high byte first.
pub fn crc_words(words: &[u16]) -> u16 {
    let mut d = XMODEM.digest();
    for w in words {
        d.update(&w.to_be_bytes());
    }
    d.finalize()
}

/// Whether `words` followed by their received checksum `crc` are consistent
/// (running the algorithm over the words and the CRC gives 0).
pub fn crc_ok(words: &[u16], crc: u16) -> bool {
    let mut d = XMODEM.digest();
    for w in words {
        d.update(&w.to_be_bytes());
    }
    d.update(&crc.to_be_bytes());
    d.finalize() == 0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crc::{CRC_16_IBM_3740, CRC_16_KERMIT};

    /// Maxon's augmented word algorithm, written out as in the reference code.
    fn calc_field_crc(words: &[u16]) -> u16 {
        let mut crc: u16 = 0;
        let mut all = words.to_vec();
        all.push(0);
        for &w in &all {
            let mut shifter: u16 = 0x8000;
            loop {
                let carry = crc & 0x8000 != 0;
                crc <<= 1;
                if w & shifter != 0 {
                    crc += 1;
                }
                if carry {
                    crc ^= 0x1021;
                }
                shifter >>= 1;
                if shifter == 0 {
                    break;
                }
            }
        }
        crc
    }

    #[test]
    fn xmodem_check_value() {
        assert_eq!(XMODEM.checksum(b"123456789"), 0x31C3);
    }

    #[test]
    fn equals_maxons_augmented_algorithm() {
        for words in [
            vec![0x0260, 0xB001, 0x0030],
            vec![0x0400, 0, 0, 0x9001, 0],
            vec![0x1001, 0x6041, 0x0100],
            vec![0xFFFF, 0x1234, 0x8000, 0x0001],
        ] {
            assert_eq!(crc_words(&words), calc_field_crc(&words), "{words:04X?}");
        }
    }

    #[test]
    fn epos4_published_vectors() {
        assert_eq!(crc_words(&[0x0260, 0xB001, 0x0030]), 0x622E);
        assert_eq!(crc_words(&[0x0400, 0, 0, 0x9001, 0]), 0x5C9A);
        assert!(crc_ok(&[0x0260, 0xB001, 0x0030], 0x622E));
        assert!(!crc_ok(&[0x0260, 0xB001, 0x0030], 0x622F));
    }

    #[test]
    fn other_ccitt_variants_are_not_the_epos_crc() {
        // RS232 ReadObject 0x6041: header 0x1001, words 0x6041, 0x0100.
        let words = [0x1001u16, 0x6041, 0x0100];
        let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_be_bytes()).collect();
        let false_ = Crc::<u16>::new(&CRC_16_IBM_3740).checksum(&bytes);
        let kermit = Crc::<u16>::new(&CRC_16_KERMIT).checksum(&bytes);
        assert_eq!(crc_words(&words), 0xF0AB);
        assert_eq!(false_, 0xFEBB);
        assert!(!crc_ok(&words, false_));
        assert!(!crc_ok(&words, kermit));
    }
}
