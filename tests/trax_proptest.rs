//! Property tests of the TraX line codec: the reader never panics on arbitrary bytes, and
//! writing then reading a message gives it back.

use proptest::prelude::*;
use rotrack::trax::message::{Message, MessageType, Parsed, parse_line};
use rotrack::trax::region;

fn kind() -> impl Strategy<Value = MessageType> {
    prop_oneof![
        Just(MessageType::Hello),
        Just(MessageType::Initialize),
        Just(MessageType::Frame),
        Just(MessageType::State),
        Just(MessageType::Quit),
    ]
}

/// Arguments may hold anything except text that reads as `key=value` with a valid key
/// (the protocol itself cannot tell those from properties).
fn arg() -> impl Strategy<Value = String> {
    any::<String>().prop_map(|s| {
        let valid_key_before_eq = s
            .split_once('=')
            .is_some_and(|(k, _)| rotrack::trax::message::is_valid_key(k.as_bytes()));
        if valid_key_before_eq {
            format!("-{s}")
        } else {
            s
        }
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn reader_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        let _ = parse_line(&bytes);
        let mut prefixed = b"@@TRAX:".to_vec();
        prefixed.extend_from_slice(&bytes);
        let _ = parse_line(&prefixed);
    }

    #[test]
    fn region_parser_never_panics(text in ".{0,80}") {
        if let Ok(r) = region::parse(&text) {
            let _ = region::target(&r);
            let _ = r.to_text();
        }
    }

    #[test]
    fn write_then_read_round_trips(
        kind in kind(),
        args in proptest::collection::vec(arg(), 0..4),
        props in proptest::collection::vec(("[A-Za-z0-9._]{0,64}", any::<String>()), 0..4),
    ) {
        let mut m = Message::new(kind);
        m.args = args;
        m.props = props;
        let line = m.to_line();
        prop_assert!(line.ends_with('\n'));
        prop_assert_eq!(line.matches('\n').count(), 1);
        prop_assert_eq!(parse_line(line.trim_end_matches('\n').as_bytes()), Parsed::Message(m));
    }
}
