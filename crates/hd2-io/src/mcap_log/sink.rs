//! The channels of one MCAP file and the buffer messages are encoded into.

#[allow(clippy::wildcard_imports)]
use super::*;

/// The channels of one MCAP file and the buffer messages are encoded into.
pub(super) struct Sink<W: LogStream> {
    writer: mcap::Writer<W>,
    /// A checkpointing stream's end (see [`checkpoint`]).
    end: Option<StreamEnd>,
    schemas: BTreeMap<String, u16>,
    channels: BTreeMap<String, u16>,
    sequence: u32,
    path: String,
    buf: Vec<u8>,
}

impl<W: LogStream> Sink<W> {
    pub(super) fn new(w: W, path: &str) -> Result<Self, LogError> {
        let end = w.stream_end();
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(1 << 20))
            .profile("")
            .library(format!("hd2 {}", env!("CARGO_PKG_VERSION")))
            .create(w)
            .map_err(|e| LogError {
                path: path.to_string(),
                message: e.to_string(),
            })?;
        Ok(Self {
            writer,
            end,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            sequence: 0,
            path: path.to_string(),
            buf: Vec::new(),
        })
    }

    pub(super) fn err(&self, e: impl std::fmt::Display) -> LogError {
        LogError {
            path: self.path.clone(),
            message: e.to_string(),
        }
    }

    pub(super) fn add(
        &mut self,
        topic: &str,
        schema: &str,
        schema_encoding: &str,
        data: &[u8],
        encoding: &str,
    ) -> Result<(), LogError> {
        let sid = match self.schemas.get(schema) {
            Some(&id) => id,
            None => {
                let id = self
                    .writer
                    .add_schema(schema, schema_encoding, data)
                    .map_err(|e| self.err(e))?;
                self.schemas.insert(schema.to_string(), id);
                id
            }
        };
        let cid = self
            .writer
            .add_channel(sid, topic, encoding, &BTreeMap::new())
            .map_err(|e| self.err(e))?;
        self.channels.insert(topic.to_string(), cid);
        Ok(())
    }

    /// A channel of one of Foxglove's schemas.
    pub(super) fn add_foxglove<T: Encode>(&mut self, topic: &str) -> Result<(), LogError> {
        let s = T::get_schema().ok_or_else(|| self.err("a Foxglove type without a schema"))?;
        self.add(
            topic,
            &s.name,
            &s.encoding,
            &s.data,
            &T::get_message_encoding(),
        )
    }

    pub(super) fn add_json(
        &mut self,
        topic: &str,
        name: &str,
        schema: &str,
    ) -> Result<(), LogError> {
        self.add(topic, name, "jsonschema", schema.as_bytes(), "json")
    }

    pub(super) fn write_bytes(&mut self, topic: &str, t_ns: u64) -> Result<(), LogError> {
        let channel_id = *self
            .channels
            .get(topic)
            .ok_or_else(|| self.err(format!("no channel {topic}")))?;
        let header = MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: t_ns,
            publish_time: t_ns,
        };
        self.sequence = self.sequence.wrapping_add(1);
        self.writer
            .write_to_known_channel(&header, &self.buf)
            .map_err(|e| LogError {
                path: self.path.clone(),
                message: e.to_string(),
            })
    }

    pub(super) fn send<T: Encode>(
        &mut self,
        topic: &str,
        t_ns: u64,
        msg: &T,
    ) -> Result<(), LogError> {
        self.buf.clear();
        msg.encode(&mut self.buf).map_err(|e| self.err(e))?;
        self.write_bytes(topic, t_ns)
    }

    /// A message already encoded (`data`), e.g. CDR.
    pub(super) fn send_raw(&mut self, topic: &str, t_ns: u64, data: &[u8]) -> Result<(), LogError> {
        self.buf.clear();
        self.buf.extend_from_slice(data);
        self.write_bytes(topic, t_ns)
    }

    pub(super) fn send_json(
        &mut self,
        topic: &str,
        t_ns: u64,
        value: &(impl serde::Serialize + ?Sized),
    ) -> Result<(), LogError> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, value).map_err(|e| self.err(e))?;
        self.write_bytes(topic, t_ns)
    }

    /// `/<arm>/robot_description` channels with their URDFs, the URDF attachments and the
    /// `device` metadata: everything a file says about the device before its first step.
    pub(super) fn describe_device(&mut self, model: &DeviceModel) -> Result<(), LogError> {
        for a in model.arms() {
            let name = a.arm.name();
            let urdf = arm_to_urdf_with_prefix(&a.arm, &format!("{name}/"));
            let topic = format!("/{name}/robot_description");
            self.add_json(&topic, "std_msgs/String", STRING_SCHEMA)?;
            self.send_json(&topic, 0, &json!({ "data": urdf }))?;
            self.writer
                .attach(&mcap::Attachment {
                    log_time: 0,
                    create_time: 0,
                    name: format!("{name}.urdf"),
                    media_type: "application/xml".into(),
                    data: std::borrow::Cow::Owned(urdf.into_bytes()),
                })
                .map_err(|e| self.err(e))?;
        }
        let device = device_metadata(model).map_err(|m| self.err(m))?;
        self.metadata("device", device)
    }

    pub(super) fn metadata(
        &mut self,
        name: &str,
        metadata: BTreeMap<String, String>,
    ) -> Result<(), LogError> {
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: name.into(),
                metadata,
            })
            .map_err(|e| self.err(e))
    }

    /// Ends the chunk in progress; on a checkpointing stream, puts everything on disk.
    pub(super) fn flush(&mut self) -> Result<(), LogError> {
        let done = match &self.end {
            Some(end) => checkpoint(&mut self.writer, end),
            None => self.writer.flush(),
        };
        done.map_err(|e| self.err(e))
    }

    /// Finishes the MCAP and completes the stream, handing it back.
    pub(super) fn finish(mut self) -> Result<W, LogError> {
        self.writer.finish().map_err(|e| self.err(e))?;
        let path = self.path.clone();
        let mut w = self.writer.into_inner();
        w.complete().map_err(|e| LogError {
            path,
            message: e.to_string(),
        })?;
        Ok(w)
    }
}
