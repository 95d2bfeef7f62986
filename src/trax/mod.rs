//! The TraX protocol as rotrack speaks it: messages, regions, images, transports, and the server
//! state machine (generic over a [`server::TrackerFactory`]). See `protocol/README.md`.

pub mod image;
pub mod message;
pub mod prefetch;
pub mod region;
pub mod server;
pub mod transport;

pub use message::{Message, MessageType, Parsed};
pub use region::{OutputKind, Region};
pub use server::{Config, Outcome, TrackerFactory, Version};
