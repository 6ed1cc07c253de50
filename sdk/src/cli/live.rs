//! The options of the commands that take Rokoko Studio's live stream (`dexforge retarget`,
//! `dexforge teleop`): `--live PORT` and `--bind ADDR`, and the receiver they open.

use clap::Args;
use dexforge::retarget::glove::Side;
use dexforge::retarget::live::RokokoReceiver;
use std::net::SocketAddr;

use super::CliError;

/// `--live PORT` and `--bind ADDR`, flattened into a command's arguments. A command that says
/// more about them, or ties `--live` to its other options, does so with `mut_arg` (the help
/// text and the conflicts are its own; the flags, values and defaults are these).
#[derive(Args)]
pub struct LiveArgs {
    /// Rokoko Studio's live stream on this UDP port (Studio's default is 14043).
    #[arg(long, value_name = "PORT")]
    pub live: Option<u16>,
    /// With --live: the address to listen on (this machine only by default).
    #[arg(long, default_value = "127.0.0.1", requires = "live")]
    pub bind: String,
}

impl LiveArgs {
    /// Opens the receiver of the right hand's stream on `--bind` and `port`, and gives the
    /// address it listens on (a free port where `port` is 0); an error names the place.
    pub fn listen(&self, port: u16) -> Result<(RokokoReceiver, SocketAddr), CliError> {
        let place = format!("{}:{port}", self.bind);
        let rx = RokokoReceiver::bind((self.bind.as_str(), port), Side::Right, 1024)
            .map_err(|e| CliError::at(&place, e))?;
        let addr = rx.local_addr().map_err(|e| CliError::at(&place, e))?;
        Ok((rx, addr))
    }
}
