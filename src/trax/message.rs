//! TraX messages: the intermediate value (type, positional arguments, ordered properties), the
//! line parser with libtrax's reader semantics (a little more tolerant), and the line writer.
//!
//! Reader rules (see `docs/trax-and-vot.md` §1.2): a message is one line starting at column 0
//! with `@@TRAX:`; the type is matched case-insensitively (`status` is `state`); tokens are quoted
//! (`"..."`) or unquoted, `\"`, `\\` and `\n` are escapes; a token whose text before the first
//! `=` is a valid key (≤ 64 characters of `[A-Za-z0-9._]`) is a property, otherwise it is a
//! positional argument. Other lines and unknown types are ignored. Unlike libtrax, a `\r` before
//! the line end is accepted anywhere, and a stray byte after a closing quote starts a new token
//! instead of silently dropping the message.

use std::fmt;

/// The prefix every protocol line starts with.
pub const PREFIX: &str = "@@TRAX:";

/// Longest valid property key (libtrax `TRAX_MAX_KEY`-style limit).
pub const MAX_KEY_LEN: usize = 64;

/// A TraX message type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MessageType {
    Hello,
    Initialize,
    Frame,
    State,
    Quit,
}

impl MessageType {
    /// The type name as written on the wire.
    pub fn as_str(self) -> &'static str {
        match self {
            MessageType::Hello => "hello",
            MessageType::Initialize => "initialize",
            MessageType::Frame => "frame",
            MessageType::State => "state",
            MessageType::Quit => "quit",
        }
    }

    /// Looks a type name up as libtrax does (`strcasecmp`, `status` = `state`).
    pub fn lookup(name: &str) -> Option<Self> {
        let n = name.to_ascii_lowercase();
        Some(match n.as_str() {
            "hello" => MessageType::Hello,
            "initialize" => MessageType::Initialize,
            "frame" => MessageType::Frame,
            "state" | "status" => MessageType::State,
            "quit" => MessageType::Quit,
            _ => return None,
        })
    }
}

impl fmt::Display for MessageType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One TraX message: type, positional arguments and properties in wire order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Message {
    pub kind: MessageType,
    pub args: Vec<String>,
    pub props: Vec<(String, String)>,
}

/// True when `key` may be written as a property key: at most 64 characters of `[A-Za-z0-9._]`.
/// The empty key is valid, as in libtrax.
pub fn is_valid_key(key: &[u8]) -> bool {
    key.len() <= MAX_KEY_LEN
        && key
            .iter()
            .all(|&b| b.is_ascii_alphanumeric() || b == b'.' || b == b'_')
}

impl Message {
    /// A message with no arguments and no properties.
    pub fn new(kind: MessageType) -> Self {
        Self {
            kind,
            args: Vec::new(),
            props: Vec::new(),
        }
    }

    /// Appends a positional argument.
    pub fn arg(mut self, value: impl Into<String>) -> Self {
        self.args.push(value.into());
        self
    }

    /// Appends a property. `key` must satisfy [`is_valid_key`]; keys are written unescaped.
    pub fn prop(mut self, key: impl Into<String>, value: impl Into<String>) -> Self {
        self.props.push((key.into(), value.into()));
        self
    }

    /// The value of the last property named `key`.
    pub fn get(&self, key: &str) -> Option<&str> {
        self.props
            .iter()
            .rev()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    /// Serialises the message as libtrax does: `@@TRAX:<type> "<arg>" "<key>=<value>" \n`, with
    /// `"`, `\` and newline escaped in arguments and values. The result is one whole line.
    pub fn to_line(&self) -> String {
        let mut out =
            String::with_capacity(16 + self.args.iter().map(|a| a.len() + 3).sum::<usize>());
        out.push_str(PREFIX);
        out.push_str(self.kind.as_str());
        out.push(' ');
        for a in &self.args {
            out.push('"');
            escape_into(a, &mut out);
            out.push_str("\" ");
        }
        for (k, v) in &self.props {
            out.push('"');
            out.push_str(k);
            out.push('=');
            escape_into(v, &mut out);
            out.push_str("\" ");
        }
        out.push('\n');
        out
    }
}

fn escape_into(s: &str, out: &mut String) {
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c => out.push(c),
        }
    }
}

/// What one input line turned out to be.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Parsed {
    /// A protocol message.
    Message(Message),
    /// Not a protocol line (log output, text before the prefix, an unknown type, a malformed
    /// type): ignored, as libtrax ignores it.
    Ignored,
}

/// Parses one line (without its `\n`; a trailing `\r` is tolerated). Never fails: anything that
/// is not a message is [`Parsed::Ignored`].
pub fn parse_line(line: &[u8]) -> Parsed {
    let line = line.strip_suffix(b"\n").unwrap_or(line);
    let Some(rest) = line.strip_prefix(PREFIX.as_bytes()) else {
        return Parsed::Ignored;
    };
    let type_len = rest
        .iter()
        .take_while(|b| b.is_ascii_alphanumeric())
        .count();
    let (name, mut rest) = rest.split_at(type_len);
    // After the type: end of line, a space, or (tolerated) `\r` characters before the end.
    match rest.first() {
        None | Some(b' ') => {}
        Some(b'\r') if rest.iter().all(|&b| b == b'\r' || b == b' ') => rest = &[],
        Some(_) => return Parsed::Ignored,
    }
    let Some(kind) = std::str::from_utf8(name).ok().and_then(MessageType::lookup) else {
        return Parsed::Ignored;
    };
    let mut msg = Message::new(kind);
    let mut i = 0;
    while i < rest.len() {
        match rest[i] {
            b' ' | b'\r' => i += 1,
            b'"' => {
                let (tok, next) = read_token(rest, i + 1, true);
                push_token(&mut msg, tok);
                i = next;
            }
            _ => {
                let (tok, next) = read_token(rest, i, false);
                push_token(&mut msg, tok);
                i = next;
            }
        }
    }
    Parsed::Message(msg)
}

/// A token being read: its bytes, and where the first unescaped `=` was.
struct Token {
    bytes: Vec<u8>,
    eq: Option<usize>,
}

/// Reads a token starting at `start`; returns it and the index just after it.
fn read_token(s: &[u8], start: usize, quoted: bool) -> (Token, usize) {
    let mut tok = Token {
        bytes: Vec::new(),
        eq: None,
    };
    let mut i = start;
    while i < s.len() {
        let b = s[i];
        match b {
            b'\\' => {
                // A trailing lone backslash is dropped.
                if let Some(&e) = s.get(i + 1) {
                    tok.bytes.push(if e == b'n' { b'\n' } else { e });
                }
                i += 2;
                continue;
            }
            b'"' if quoted => return (tok, i + 1),
            b' ' if !quoted => return (tok, i + 1),
            // An unquoted token also ends at a `\r` that only precedes the line end.
            b'\r' if !quoted && s[i..].iter().all(|&c| c == b'\r' || c == b' ') => {
                return (tok, s.len());
            }
            b'=' if tok.eq.is_none() => tok.eq = Some(tok.bytes.len()),
            _ => {}
        }
        tok.bytes.push(b);
        i += 1;
    }
    // End of line inside a token (e.g. an unterminated quote): the token ends here.
    (tok, s.len())
}

fn push_token(msg: &mut Message, tok: Token) {
    if let Some(eq) = tok.eq {
        let (key, value) = tok.bytes.split_at(eq);
        if is_valid_key(key) {
            msg.props.push((lossy(key), lossy(&value[1..])));
            return;
        }
    }
    msg.args.push(lossy(&tok.bytes));
}

fn lossy(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn msg(line: &str) -> Message {
        match parse_line(line.as_bytes()) {
            Parsed::Message(m) => m,
            Parsed::Ignored => panic!("ignored: {line:?}"),
        }
    }

    fn ignored(line: &str) -> bool {
        parse_line(line.as_bytes()) == Parsed::Ignored
    }

    #[test]
    fn parses_quoted_args_and_properties() {
        let m = msg(
            r#"@@TRAX:initialize "file://<TMPDIR>/a b/\"q\".jpg" "10.0000,20.0000,30.0000,40.0000" "init.prop=x=y" "#,
        );
        assert_eq!(m.kind, MessageType::Initialize);
        assert_eq!(
            m.args,
            vec![
                r#"file://<TMPDIR>/a b/"q".jpg"#,
                "10.0000,20.0000,30.0000,40.0000"
            ]
        );
        assert_eq!(m.props, vec![("init.prop".to_string(), "x=y".to_string())]);
    }

    #[test]
    fn type_is_case_insensitive_and_status_is_state() {
        assert_eq!(msg(r#"@@TRAX:STATE "1,2,3,4""#).kind, MessageType::State);
        assert_eq!(msg(r#"@@TRAX:status "1,2,3,4""#).kind, MessageType::State);
        assert_eq!(msg("@@TRAX:Quit").kind, MessageType::Quit);
    }

    #[test]
    fn non_protocol_lines_and_unknown_types_are_ignored() {
        assert!(ignored(r#" @@TRAX:state "1,1,1,1""#));
        assert!(ignored("more log @@TRAX:hello fake"));
        assert!(ignored(r#"@@TRAX:bogus "1""#));
        assert!(ignored("some log"));
        assert!(ignored(""));
        assert!(ignored("@@TRAX:state-x \"1\""));
        assert!(ignored("@@trax:state \"1\""));
    }

    #[test]
    fn crlf_is_a_line_end() {
        let m = msg("@@TRAX:state \"1,2,3,4\"\r");
        assert_eq!(m.args, vec!["1,2,3,4"]);
        let m = msg("@@TRAX:state 1,2,3,4 confidence=0.5\r");
        assert_eq!(m.args, vec!["1,2,3,4"]);
        assert_eq!(m.get("confidence"), Some("0.5"));
        let m = msg("@@TRAX:initialize\r");
        assert!(m.args.is_empty() && m.props.is_empty());
        let m = msg("@@TRAX:frame \"a\" \r");
        assert_eq!(m.args, vec!["a"]);
    }

    #[test]
    fn unquoted_tokens_and_escapes() {
        let m = msg(r"@@TRAX:hello trax.version=1 trax.name=MosseRust a\ b c\nd");
        assert_eq!(m.get("trax.version"), Some("1"));
        assert_eq!(m.get("trax.name"), Some("MosseRust"));
        assert_eq!(m.args, vec!["a b", "c\nd"]);
    }

    #[test]
    fn escaped_property_value_decodes() {
        let m = msg(r#"@@TRAX:state "1,2,3,4" "msg=a \"quoted\" \\ back\nslash" "conf=0.9""#);
        assert_eq!(m.get("msg"), Some("a \"quoted\" \\ back\nslash"));
        assert_eq!(m.get("conf"), Some("0.9"));
    }

    #[test]
    fn invalid_key_makes_a_positional_argument() {
        let m = msg(r#"@@TRAX:state "1,2,3,4" "bad-key=1""#);
        assert_eq!(m.args, vec!["1,2,3,4", "bad-key=1"]);
        let long = format!("@@TRAX:state \"{}=1\"", "k".repeat(65));
        assert_eq!(msg(&long).args.len(), 1);
        let ok = format!("@@TRAX:state \"{}=1\"", "k".repeat(64));
        assert_eq!(msg(&ok).props.len(), 1);
    }

    #[test]
    fn empty_values_and_extra_spaces() {
        let m = msg(r#"@@TRAX:state    "1,2,3,4"    "x="   "#);
        assert_eq!(m.args, vec!["1,2,3,4"]);
        assert_eq!(m.get("x"), Some(""));
        assert_eq!(msg(r#"@@TRAX:frame """#).args, vec![""]);
    }

    #[test]
    fn stray_byte_after_quote_starts_a_new_token() {
        assert_eq!(msg(r#"@@TRAX:state "1"x"#).args, vec!["1", "x"]);
        assert_eq!(
            msg(r#"@@TRAX:state "unterminated"#).args,
            vec!["unterminated"]
        );
    }

    #[test]
    fn writer_matches_libtrax_format() {
        let m = Message::new(MessageType::State)
            .arg("1.0000,2.0000,3.0000,4.0000")
            .prop("confidence", "0.5000");
        assert_eq!(
            m.to_line(),
            "@@TRAX:state \"1.0000,2.0000,3.0000,4.0000\" \"confidence=0.5000\" \n"
        );
        assert_eq!(Message::new(MessageType::Quit).to_line(), "@@TRAX:quit \n");
        let q = Message::new(MessageType::Quit).prop("trax.reason", "giving up");
        assert_eq!(q.to_line(), "@@TRAX:quit \"trax.reason=giving up\" \n");
    }

    #[test]
    fn writer_escapes_and_reader_decodes_back() {
        let value = "a \"quoted\" \\ back\nslash";
        let m = Message::new(MessageType::State)
            .arg("1,2,3,4")
            .prop("msg", value);
        let line = m.to_line();
        assert_eq!(
            line,
            "@@TRAX:state \"1,2,3,4\" \"msg=a \\\"quoted\\\" \\\\ back\\nslash\" \n"
        );
        assert_eq!(line.matches('\n').count(), 1);
        assert_eq!(msg(&line), m);
    }
}
