//! IPC messages as the core and the host read them: a `HostToCore` and a
//! `CoreToHost` of arbitrary field values (version, kind, command, state
//! checks), and plan chunks whose framing is valid (so the assembler's CRC
//! and length checks pass) around an arbitrary payload, which postcard then
//! decodes as a plan and scene snapshot; also chunks of arbitrary fields.
#![no_main]

use libfuzzer_sys::fuzz_target;
use twinarm_shared::ipc::{
    CHUNK_BYTES, CoreState, CoreToHostKind, HostCommand, HostToCoreKind, MAX_PLAN_BYTES, PlanAssembler, PlanChunk,
    check_version, crc32, message_text,
};

fn u16_at(d: &[u8], i: usize) -> u16 {
    u16::from_le_bytes([d.get(i).copied().unwrap_or(0), d.get(i + 1).copied().unwrap_or(0)])
}

fn u32_at(d: &[u8], i: usize) -> u32 {
    u32::from(u16_at(d, i)) | (u32::from(u16_at(d, i + 2)) << 16)
}

fuzz_target!(|data: &[u8]| {
    let Some((&mode, rest)) = data.split_first() else {
        return;
    };
    // the message fields every receiver checks first
    let _ = check_version(u16_at(rest, 0));
    let _ = HostToCoreKind::from_wire(u16_at(rest, 2));
    let _ = CoreToHostKind::from_wire(u16_at(rest, 2));
    let _ = HostCommand::from_wire(rest.get(4).copied().unwrap_or(0));
    let _ = CoreState::from_wire(rest.get(4).copied().unwrap_or(0));
    let mut message = [0u8; twinarm_shared::ipc::MESSAGE_BYTES];
    let n = rest.len().min(message.len());
    message[..n].copy_from_slice(&rest[..n]);
    let _ = message_text(&message);

    let mut asm = PlanAssembler::new();
    if mode & 1 == 0 {
        // a valid framing of an arbitrary payload: the decoder sees arbitrary bytes
        let payload = &rest[..rest.len().min(MAX_PLAN_BYTES)];
        let count = payload.len().div_ceil(CHUNK_BYTES).max(1);
        for (i, piece) in payload
            .chunks(CHUNK_BYTES)
            .chain(core::iter::once(&[][..]))
            .take(count)
            .enumerate()
        {
            let mut c = PlanChunk::EMPTY;
            c.plan_id = 7;
            c.index = i as u16;
            c.count = count as u16;
            c.len = piece.len() as u16;
            c.total_len = payload.len() as u32;
            c.bytes[..piece.len()].copy_from_slice(piece);
            c.crc = crc32(piece);
            c.trajectory_digest = 0;
            let _ = asm.push(&c);
        }
    } else {
        // chunks of arbitrary fields, in arbitrary order
        for head in rest.chunks(32) {
            let mut c = PlanChunk::EMPTY;
            c.plan_id = u32_at(head, 0);
            c.index = u16_at(head, 4) % 16;
            c.count = u16_at(head, 6) % 16;
            c.len = u16_at(head, 8) % (CHUNK_BYTES as u16 + 2);
            c.total_len = u32_at(head, 10) % (MAX_PLAN_BYTES as u32 + 2);
            let body = head.get(14..).unwrap_or(&[]);
            c.bytes[..body.len()].copy_from_slice(body);
            c.crc = if head.first().is_some_and(|b| b & 1 == 1) {
                crc32(&c.bytes[..usize::from(c.len).min(CHUNK_BYTES)])
            } else {
                u32_at(head, 14)
            };
            let _ = asm.push(&c);
        }
    }
});
