//! A CSV body streamed in chunks, so that memory stays flat however large
//! the study: the export's rows are written on a task of their own and leave
//! in chunks of about 32 KiB.

use std::io;
use std::sync::{Arc, Mutex};

use axum::body::{Body, Bytes};
use axum::http::header::{CONTENT_DISPOSITION, CONTENT_TYPE};
use axum::http::{HeaderName, HeaderValue};
use axum::response::{IntoResponse, Response};
use futures_util::{Stream, StreamExt, stream};
use tokio::sync::mpsc;

use crate::service::exports::SCHEMA_VERSION;

/// A buffer the CSV writer fills and the stream empties.
#[derive(Clone, Default)]
struct Chunk(Arc<Mutex<Vec<u8>>>);

impl io::Write for Chunk {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.0.lock().expect("chunk lock").extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Chunk {
    fn len(&self) -> usize {
        self.0.lock().expect("chunk lock").len()
    }

    fn take(&self) -> Vec<u8> {
        std::mem::take(&mut *self.0.lock().expect("chunk lock"))
    }
}

/// The client went away: stop producing.
#[derive(Debug)]
pub struct Disconnected;

/// Where an export writes its rows; they leave in chunks of about 32 KiB.
pub struct CsvSink {
    tx: mpsc::Sender<Result<Bytes, io::Error>>,
    writer: csv::Writer<Chunk>,
    chunk: Chunk,
}

const CHUNK: usize = 32 * 1024;

impl CsvSink {
    fn new(tx: mpsc::Sender<Result<Bytes, io::Error>>) -> Self {
        let chunk = Chunk::default();
        CsvSink {
            tx,
            writer: csv::WriterBuilder::new()
                .has_headers(false)
                .from_writer(chunk.clone()),
            chunk,
        }
    }

    pub async fn row(&mut self, record: Vec<String>) -> Result<(), Disconnected> {
        self.writer.write_record(&record).map_err(|_| Disconnected)?;
        if self.chunk.len() >= CHUNK {
            self.send().await?;
        }
        Ok(())
    }

    async fn send(&mut self) -> Result<(), Disconnected> {
        let bytes = self.chunk.take();
        self.tx
            .send(Ok(Bytes::from(bytes)))
            .await
            .map_err(|_| Disconnected)
    }

    /// Sends what is left.
    pub async fn finish(mut self) -> Result<(), Disconnected> {
        self.writer.flush().map_err(|_| Disconnected)?;
        if self.chunk.len() > 0 {
            self.send().await?;
        }
        Ok(())
    }

    /// Writes every record, then what is left: the first record that could
    /// not be made ends the body with its error (`fail`), and a client that
    /// went away stops the export.
    pub async fn write_all(mut self, records: impl Stream<Item = Result<Vec<String>, String>>) {
        let mut records = std::pin::pin!(records);
        while let Some(record) = records.next().await {
            let record = match record {
                Ok(r) => r,
                Err(e) => return self.fail(e).await,
            };
            if self.row(record).await.is_err() {
                return;
            }
        }
        let _ = self.finish().await;
    }

    /// Ends the body with an error, so that a broken export is never
    /// mistaken for a complete one.
    pub async fn fail(self, message: String) {
        tracing::error!(error = %message, "export failed");
        let _ = self.tx.send(Err(io::Error::other(message))).await;
    }
}

/// A streamed CSV response: the header row (none if `header` is empty, as
/// a platform's own format may want), then whatever `produce` writes.
pub fn csv_response<F, Fut>(filename: &str, header: Vec<String>, produce: F) -> Response
where
    F: FnOnce(CsvSink) -> Fut + Send + 'static,
    Fut: Future<Output = ()> + Send + 'static,
{
    let (tx, rx) = mpsc::channel::<Result<Bytes, io::Error>>(4);
    tokio::spawn(async move {
        let mut sink = CsvSink::new(tx);
        if header.is_empty() || sink.row(header).await.is_ok() {
            produce(sink).await;
        }
    });
    // Fused: the compression layer polls the body once more after its end,
    // and a bare `unfold` panics when polled again.
    let body = Body::from_stream(
        stream::unfold(rx, |mut rx| async move { rx.recv().await.map(|item| (item, rx)) }).fuse(),
    );
    let disposition = format!("attachment; filename=\"{}\"", filename.replace('/', "-"));
    (
        [
            (CONTENT_TYPE, HeaderValue::from_static("text/csv; charset=utf-8")),
            (
                CONTENT_DISPOSITION,
                HeaderValue::from_str(&disposition).expect("an ASCII file name"),
            ),
            (
                HeaderName::from_static("x-schema-version"),
                HeaderValue::from_static(SCHEMA_VERSION),
            ),
        ],
        body,
    )
        .into_response()
}
