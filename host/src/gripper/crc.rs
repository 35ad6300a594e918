//! CRC-16/MODBUS: reflected polynomial 0xA001 (0x8005), initial value 0xFFFF,
//! no final xor; sent low byte first at the end of every RTU frame.

/// CRC-16/MODBUS of `bytes`.
pub fn crc16_modbus(bytes: &[u8]) -> u16 {
    let mut crc: u16 = 0xFFFF;
    for &b in bytes {
        crc ^= u16::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 1 { (crc >> 1) ^ 0xA001 } else { crc >> 1 };
        }
    }
    crc
}

/// Appends the CRC of `frame` to it, low byte first; `false` (and `frame`
/// unchanged) when it has no room for two more bytes.
pub fn append_crc<const N: usize>(frame: &mut heapless::Vec<u8, N>) -> bool {
    let crc = crc16_modbus(frame);
    frame.extend_from_slice(&crc.to_le_bytes()).is_ok()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn check_value_of_the_standard_string_is_4b37() {
        // the catalogue check value of CRC-16/MODBUS
        assert_eq!(crc16_modbus(b"123456789"), 0x4B37);
    }

    #[test]
    fn dh_example_frame_ends_in_its_crc() {
        // DH-Robotics' example frame (docs/cell-facts.md, the gripper's registers): `01 06 01 03 01 F4 78 21`
        let mut f = heapless::Vec::<u8, 8>::from_slice(&[0x01, 0x06, 0x01, 0x03, 0x01, 0xF4]).unwrap();
        assert!(append_crc(&mut f));
        assert_eq!(f, [0x01, 0x06, 0x01, 0x03, 0x01, 0xF4, 0x78, 0x21]);
    }

    #[test]
    fn a_frame_with_its_crc_has_crc_zero() {
        // the residue property of this CRC: crc(frame ++ crc_le) == 0
        let mut f = heapless::Vec::<u8, 8>::from_slice(&[0x01, 0x03, 0x06, 0x0A, 0x00, 0x01]).unwrap();
        assert!(append_crc(&mut f));
        assert_eq!(crc16_modbus(&f), 0);
    }
}
