//! The TraX protocol as rotrack speaks it: messages, regions, images, transports, server.
