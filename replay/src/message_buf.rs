use aeos_types::MessageKind;

/// Bytes of one message in an 8-aligned buffer of its type's full size, so that they can be
/// viewed as the type in place (the largest message is 1 MB: never copied to the stack).
#[derive(Debug, Clone)]
pub struct MessageBuf {
    words: Vec<u64>,
    kind: MessageKind,
}

impl MessageBuf {
    pub fn new(kind: MessageKind) -> Self {
        Self {
            words: vec![0; kind.size().div_ceil(8)],
            kind,
        }
    }

    pub fn kind(&self) -> MessageKind {
        self.kind
    }

    /// Makes this a message of `kind` holding `bytes` (a prefix of it), the rest zero.
    /// Returns false when `bytes` is longer than the type.
    pub fn fill(&mut self, kind: MessageKind, bytes: &[u8]) -> bool {
        if bytes.len() > kind.size() {
            return false;
        }
        self.words.clear();
        self.words.resize(kind.size().div_ceil(8), 0);
        self.kind = kind;
        self.bytes_mut()[..bytes.len()].copy_from_slice(bytes);
        true
    }

    pub fn bytes(&self) -> &[u8] {
        &bytemuck::cast_slice(&self.words)[..self.kind.size()]
    }

    pub fn bytes_mut(&mut self) -> &mut [u8] {
        let size = self.kind.size();
        &mut bytemuck::cast_slice_mut(&mut self.words)[..size]
    }

    /// The message as its type, if `T` is this buffer's kind.
    pub fn view<T: aeos_types::Message>(&self) -> Option<&T> {
        (T::TYPE_NAME == self.kind.type_name())
            .then(|| bytemuck::try_from_bytes::<T>(self.bytes()).ok())
            .flatten()
    }

    /// The message as its type, to write in place, if `T` is this buffer's kind.
    pub fn view_mut<T: aeos_types::Message>(&mut self) -> Option<&mut T> {
        if T::TYPE_NAME != self.kind.type_name() {
            return None;
        }
        bytemuck::try_from_bytes_mut::<T>(self.bytes_mut()).ok()
    }

    pub fn used_len(&self) -> usize {
        self.kind
            .used_len_of(self.bytes())
            .unwrap_or(self.kind.size())
    }

    pub fn time_ns(&self) -> u64 {
        self.kind.time_of(self.bytes()).unwrap_or(0)
    }
}
