//! Whole SDO transfers over a [`Transport`], blocking until they end: what a tool does (the
//! `flexstage sdo` command) and what a test does against a node on a bus.
//!
//! The [`SdoClient`] decides every frame; this module only carries them: the requests to
//! `0x600 + node`, the responses from `0x580 + node` (every other frame on the bus is
//! skipped), and the client's timeout on the transport's clock.

use std::time::Duration;

use super::Transport;
use crate::errors::Error;
use crate::ids::{MessageKind, NodeId};
use crate::protocol::{Message, SdoFrame};
use crate::sdo::{ClientStep, FRAME_LEN, ObjectAddress, SdoClient, SdoConfigError, SdoError};

/// Why a blocking transfer failed.
#[derive(Debug, thiserror::Error)]
pub enum TransferError {
    /// The SDO transfer failed: an abort (either side), a timeout, or a refused start.
    #[error(transparent)]
    Sdo(#[from] SdoError),
    /// The bus failed.
    #[error("node {node}: {source}")]
    Bus {
        /// The node of the transfer.
        node: NodeId,
        /// The transport's error.
        source: Error,
    },
    /// The timeout is not a finite number of seconds above 0.
    #[error(transparent)]
    Config(#[from] SdoConfigError),
}

/// Reads `addr` from node `node`'s SDO server; the server must answer each frame within
/// `timeout_s`.
pub fn read(
    transport: &dyn Transport,
    node: NodeId,
    addr: ObjectAddress,
    timeout_s: f64,
) -> Result<Vec<u8>, TransferError> {
    let mut client = SdoClient::new(timeout_s)?;
    let first = client.start_read(addr, now_s(transport))?;
    run(transport, node, &mut client, first).map(|data| data.unwrap_or_default())
}

/// Writes `data` to `addr` of node `node`'s SDO server; the server must answer each frame
/// within `timeout_s`.
pub fn write(
    transport: &dyn Transport,
    node: NodeId,
    addr: ObjectAddress,
    data: &[u8],
    timeout_s: f64,
) -> Result<(), TransferError> {
    let mut client = SdoClient::new(timeout_s)?;
    let first = client.start_write(addr, data, now_s(transport))?;
    run(transport, node, &mut client, first).map(|_| ())
}

fn now_s(transport: &dyn Transport) -> f64 {
    transport.now().as_secs_f64()
}

fn send(
    transport: &dyn Transport,
    node: NodeId,
    data: [u8; FRAME_LEN],
) -> Result<(), TransferError> {
    transport
        .send_message(&Message::SdoRequest(SdoFrame { node, data }))
        .map_err(|source| TransferError::Bus { node, source })
}

/// Sends `first` and carries the transfer to its end: `Some(data)` for a read, `None` for a
/// write.
fn run(
    transport: &dyn Transport,
    node: NodeId,
    client: &mut SdoClient,
    first: [u8; FRAME_LEN],
) -> Result<Option<Vec<u8>>, TransferError> {
    send(transport, node, first)?;
    let response_id = MessageKind::SdoResponse.can_id(node);
    loop {
        let step = match transport
            .recv_timeout(Duration::from_millis(10))
            .map_err(|source| TransferError::Bus { node, source })?
        {
            Some(rx) => match rx.frame() {
                Some(frame) if frame.id() == response_id && frame.data().len() == FRAME_LEN => {
                    client.on_response(frame.data(), rx.timestamp.as_secs_f64())
                }
                _ => continue,
            },
            None => match client.poll(now_s(transport)) {
                Some(step) => step,
                None => continue,
            },
        };
        match step {
            ClientStep::Send(next) => send(transport, node, next)?,
            ClientStep::Read(data) => return Ok(Some(data)),
            ClientStep::Written => return Ok(None),
            ClientStep::Failed { error, send: abort } => {
                if let Some(frame) = abort {
                    send(transport, node, frame)?;
                }
                return Err(error.into());
            }
            ClientStep::Ignored => continue,
        }
    }
}
