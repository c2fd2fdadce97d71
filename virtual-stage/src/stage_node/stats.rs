//! [`NodeStats`]: the counters of a node, and their summary as text.

use std::fmt;

/// Counters of a node.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct NodeStats {
    /// SYNCs handled.
    pub syncs: u64,
    /// Reading frames sent (after drops; delayed ones once they go out).
    pub readings_sent: u64,
    /// Readings not sent by the drop fault injection.
    pub readings_dropped: u64,
    /// Readings held back by the delay fault injection.
    pub readings_delayed: u64,
    /// Command frames accepted (stored for the next SYNC).
    pub commands_received: u64,
    /// Commands that took effect at a SYNC.
    pub commands_applied: u64,
    /// Command frames ignored: axis not enabled, safe-stopping, faulted, node not operational,
    /// or an axis the node does not have.
    pub commands_ignored: u64,
    /// Commands clamped to the amplifier range.
    pub commands_clamped: u64,
    /// Command sequence numbers missed (gaps), all axes.
    pub command_seq_missed: u64,
    /// Frames that failed to decode (wrong length, reserved bits, out-of-range values).
    pub malformed_frames: u64,
    /// PDOs not processed: an RPDO of a length other than its mapping's (EMCY `0x8210` /
    /// `0x8220`) or one whose object refused its value, a TPDO an object refused to pack.
    pub pdo_errors: u64,
    /// SYNCs not processed: a length other than the synchronous counter overflow value
    /// `0x1019` asks for (EMCY `0x8240`).
    pub sync_errors: u64,
    /// Frames not for this node (other nodes, unknown ids, remote frames).
    pub foreign_frames: u64,
    /// Frames on one of the node's own transmit ids, from another sender (EMCY `0x8150`).
    pub id_collisions: u64,
    /// Bus error events received.
    pub bus_errors: u64,
    /// Heartbeats sent.
    pub heartbeats_sent: u64,
    /// EMCY frames sent.
    pub emergencies_sent: u64,
    /// SDO frames sent on `0x580 + node`: responses and aborts (the SDO timeout's too).
    pub sdo_responses_sent: u64,
    /// Command watchdog expiries.
    pub watchdog_trips: u64,
    /// Frames not sent because the node is silent (fault injection).
    pub suppressed_frames: u64,
    /// Frames the transport refused to send.
    pub send_errors: u64,
    /// Simulated time the physics advanced, s.
    pub physics_time_s: f64,
    /// Wall-clock time spent in the physics, s.
    pub physics_wall_s: f64,
}

impl fmt::Display for NodeStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "SYNCs handled          {}", self.syncs)?;
        writeln!(
            f,
            "readings sent          {} (dropped {}, delayed {})",
            self.readings_sent, self.readings_dropped, self.readings_delayed
        )?;
        writeln!(
            f,
            "commands               {} received, {} applied, {} ignored, {} clamped, {} missed (seq gaps)",
            self.commands_received,
            self.commands_applied,
            self.commands_ignored,
            self.commands_clamped,
            self.command_seq_missed
        )?;
        writeln!(
            f,
            "frames                 {} malformed, {} PDO errors, {} SYNC errors, {} foreign, {} ID collisions, {} bus errors, {} send errors, {} suppressed",
            self.malformed_frames,
            self.pdo_errors,
            self.sync_errors,
            self.foreign_frames,
            self.id_collisions,
            self.bus_errors,
            self.send_errors,
            self.suppressed_frames
        )?;
        writeln!(
            f,
            "heartbeats / EMCY / SDO {} / {} / {}; watchdog trips {}",
            self.heartbeats_sent,
            self.emergencies_sent,
            self.sdo_responses_sent,
            self.watchdog_trips
        )?;
        let per = if self.physics_time_s > 0.0 {
            self.physics_wall_s / self.physics_time_s
        } else {
            0.0
        };
        write!(
            f,
            "physics                {:.3} s simulated in {:.3} s ({per:.2} s per simulated s)",
            self.physics_time_s, self.physics_wall_s
        )
    }
}
