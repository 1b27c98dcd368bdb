//! A recording as a [`SampleSource`]: its sensor streams merged in time order, so a recorded walk
//! goes through the same loop as the devices and the simulator. Its clock is the recording's: now
//! is the time of the newest sample read.

use super::{Dataset, DatasetError, ReadOptions, Record, Records};
use crate::sensors::{Sample, SampleSource, SourceError, Time};

impl Dataset {
    /// The sensor samples of the streams `options` selects, in time order, images decoded
    /// (brake commands, which are not sensor data, left out).
    pub fn samples(
        &self,
        options: ReadOptions,
    ) -> impl Iterator<Item = Result<Sample, DatasetError>> + '_ {
        self.records_with(ReadOptions {
            decode_images: true,
            brakes: false,
            ..options
        })
        .filter_map(|r| match r {
            Ok(Record::Sample(s)) => Some(Ok(s)),
            Ok(_) => None,
            Err(e) => Some(Err(e)),
        })
    }
}

pub struct DatasetSource<'a> {
    records: Records<'a>,
    now: Time,
    done: bool,
    error: Option<DatasetError>,
}

impl<'a> DatasetSource<'a> {
    /// The streams `options` selects (brake commands and undecoded images are never yielded).
    pub fn new(dataset: &'a Dataset, options: ReadOptions) -> Self {
        DatasetSource {
            records: dataset.records_with(ReadOptions {
                decode_images: true,
                brakes: false,
                ..options
            }),
            now: f64::NEG_INFINITY,
            done: false,
            error: None,
        }
    }

    /// The error that ended the reading, if one did (the loop only sees its message).
    pub fn take_error(&mut self) -> Option<DatasetError> {
        self.error.take()
    }
}

impl SampleSource for DatasetSource<'_> {
    fn next_sample(&mut self, _timeout_s: f64) -> Result<Option<Sample>, SourceError> {
        while !self.done {
            match self.records.next() {
                None => self.done = true,
                Some(Err(e)) => {
                    self.done = true;
                    let message = e.to_string();
                    self.error = Some(e);
                    return Err(SourceError::Other(message));
                }
                Some(Ok(Record::Sample(s))) => {
                    self.now = self.now.max(s.t());
                    return Ok(Some(s));
                }
                Some(Ok(_)) => {}
            }
        }
        Ok(None)
    }

    fn now(&self) -> Time {
        self.now
    }

    fn finished(&self) -> bool {
        self.done
    }

    fn real_time(&self) -> bool {
        false
    }
}
